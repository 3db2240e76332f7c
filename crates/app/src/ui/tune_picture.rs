//! The picture of a tune on two protocols: every trial's two scores against each
//! other, the Pareto front (the trials no other beats on both) joined and marked, the
//! best of the weighted objective ringed; drawn with egui_plot through the headless
//! path, as the other figures.

use egui::{Color32, RichText};
use egui_plot::{Legend, Line, LineStyle, MarkerShape, Plot, PlotPoints, Points};

/// What the picture shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ParetoPicture {
    caption: String,
    /// The two protocols' names: the x axis's, the y axis's.
    axes: [String; 2],
    /// Every scored trial's (x, y).
    trials: Vec<[f64; 2]>,
    /// The front, in the order of x.
    front: Vec<[f64; 2]>,
    /// The best trial of the weighted objective.
    best: Option<[f64; 2]>,
}

impl ParetoPicture {
    pub fn new(
        caption: String,
        axes: [String; 2],
        trials: Vec<[f64; 2]>,
        mut front: Vec<[f64; 2]>,
        best: Option<[f64; 2]>,
    ) -> Self {
        front.sort_by(|a, b| a[0].total_cmp(&b[0]));
        ParetoPicture {
            caption,
            axes,
            trials,
            front,
            best,
        }
    }
}

const TRIAL: Color32 = Color32::from_rgb(150, 150, 160);
const FRONT: Color32 = Color32::from_rgb(200, 60, 30);
const BEST: Color32 = Color32::from_rgb(0, 90, 180);

/// The picture filling `ui`.
pub(crate) fn pareto_ui(ui: &mut egui::Ui, picture: &ParetoPicture) {
    let size = ui.available_size();
    ui.vertical(|ui| {
        let caption = ui.label(RichText::new(&picture.caption).size(15.0).strong());
        let height = (size.y - caption.rect.height() - 2.0 * ui.spacing().item_spacing.y).max(80.0);
        Plot::new("pareto")
            .width(size.x)
            .height(height)
            .legend(Legend::default().position(egui_plot::Corner::LeftBottom))
            .x_axis_label(picture.axes[0].clone())
            .y_axis_label(picture.axes[1].clone())
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .allow_double_click_reset(false)
            .show(ui, |plot| {
                plot.points(
                    Points::new("trials", PlotPoints::from(picture.trials.clone()))
                        .color(TRIAL)
                        .radius(2.5),
                );
                plot.line(
                    Line::new("Pareto front", PlotPoints::from(picture.front.clone()))
                        .color(FRONT)
                        .style(LineStyle::dashed_dense())
                        .width(1.5),
                );
                plot.points(
                    Points::new("Pareto front", PlotPoints::from(picture.front.clone()))
                        .color(FRONT)
                        .radius(4.5),
                );
                if let Some(best) = picture.best {
                    plot.points(
                        Points::new("best of the objective", vec![best])
                            .shape(MarkerShape::Circle)
                            .filled(false)
                            .color(BEST)
                            .radius(9.0),
                    );
                }
            });
    });
}

/// The picture as a whole frame (the headless path): white for print unless dark.
pub fn pareto_frame_ui(ui: &mut egui::Ui, picture: &ParetoPicture) {
    super::look::print_frame_ui(ui, |ui| pareto_ui(ui, picture));
}
