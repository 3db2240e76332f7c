//! The pictures of the compute commands (`basin --out`, `basin-merge --out`,
//! `robustness --out`, `leaderboard --out`, `replay --out`): drawn by the app's frame routine where this binary has it (the
//! feature `render`), refused in words where it has not, before any run starts.

use pendubot_batch::Map;
use pendubot_batch::robustness::leaderboard::{Board, Row};
use pendubot_batch::robustness::{Protocol, RunRecord, Scores, Tuned};
use pendubot_core::record::ReplayReport;
use pendubot_core::scenario::Scenario;

#[cfg(feature = "render")]
pub(crate) use drawn::{Painter, parse_size};
#[cfg(not(feature = "render"))]
pub(crate) use refused::{Painter, parse_size};

#[cfg(feature = "render")]
mod drawn {
    use anyhow::{Context, Result};

    use pendubot_app::headless::{FrameMaker, map_frame_scale};
    use pendubot_app::ui::leaderboard_picture::{BoardPicture, board_frame_ui};
    use pendubot_app::ui::replay_picture::{ReplayPicture, replay_frame_ui};
    use pendubot_app::ui::robustness_picture::{Picture, picture_frame_ui};
    use pendubot_app::ui::tune_picture::{ParetoPicture, pareto_frame_ui};

    use super::*;

    pub(crate) use pendubot_app::headless::parse_size;

    /// Draws pictures offscreen on a GPU adapter.
    pub(crate) struct Painter(FrameMaker);

    impl Painter {
        /// The adapter the picture of `what` is drawn on.
        pub(crate) fn new(adapter: Option<&str>, what: &str) -> Result<Painter> {
            let maker = FrameMaker::new(adapter).with_context(|| format!("--out draws the {what} on a GPU adapter"))?;
            Ok(Painter(maker))
        }

        /// The adapter a picture of `what` of `size` is drawn on, found, and the size
        /// refused where this adapter cannot draw it, before any work starts.
        pub(crate) fn for_size(adapter: Option<&str>, what: &str, size: [u32; 2]) -> Result<Painter> {
            let painter = Painter::new(adapter, what)?;
            painter.0.check_size(size, map_frame_scale(size))?;
            Ok(painter)
        }

        /// A map's heatmap, RGBA.
        pub(crate) fn map(&mut self, map: &Map, scenario: &Scenario, backend: &str, size: [u32; 2]) -> Result<Vec<u8>> {
            Ok(self.0.render_map(map, scenario, backend, size)?.rgba)
        }

        /// A protocol's scores, one panel per criterion, in the light theme, RGBA.
        pub(crate) fn robustness(
            &mut self,
            size: [u32; 2],
            protocol: &Protocol,
            name: &str,
            records: &[RunRecord],
            scores: &Scores,
        ) -> Result<Vec<u8>> {
            let picture = Picture::new(protocol, name, records, scores);
            self.light(size, |ui| picture_frame_ui(ui, &picture))
        }

        /// A board's ranked rows, a panel per column, in the light theme, RGBA.
        pub(crate) fn leaderboard(
            &mut self,
            size: [u32; 2],
            board: &Board,
            rows: &[Row],
            titles: &[String],
        ) -> Result<Vec<u8>> {
            let picture = BoardPicture::new(board, rows, titles);
            self.light(size, |ui| board_frame_ui(ui, &picture))
        }

        /// A replay's errors against the horizon and its whole run overlaid, in the
        /// light theme, RGBA.
        pub(crate) fn replay(
            &mut self,
            size: [u32; 2],
            report: &ReplayReport,
            caption: String,
            threshold: f64,
        ) -> Result<Vec<u8>> {
            let picture = ReplayPicture::new(report, caption, threshold);
            self.light(size, |ui| replay_frame_ui(ui, &picture))
        }

        /// A tune's trials on two protocols against each other, its Pareto front
        /// marked, in the light theme, RGBA.
        pub(crate) fn pareto(&mut self, size: [u32; 2], protocols: &[Protocol], tuned: &Tuned) -> Result<Vec<u8>> {
            let pair = |s: &Option<Vec<f64>>| s.as_ref().and_then(|s| Some([*s.first()?, *s.get(1)?]));
            let trials: Vec<[f64; 2]> = tuned.trials.iter().filter_map(|t| pair(&t.scores)).collect();
            let front: Vec<[f64; 2]> = tuned.pareto().iter().filter_map(|t| pair(&t.scores)).collect();
            let name = |i: usize| protocols.get(i).map_or_else(String::new, |p| p.name.clone());
            let caption = format!(
                "tune: {} trials on {} and {}; the Pareto front has {}",
                trials.len(),
                name(0),
                name(1),
                front.len()
            );
            let picture = ParetoPicture::new(caption, [name(0), name(1)], trials, front, pair(&tuned.best.scores));
            self.light(size, |ui| pareto_frame_ui(ui, &picture))
        }

        /// `draw` as a frame of `size` in the light theme (for print), RGBA; the
        /// context's theme is left as it was.
        fn light(&mut self, size: [u32; 2], draw: impl FnMut(&mut egui::Ui)) -> Result<Vec<u8>> {
            let ctx = self.0.context().clone();
            let theme = ctx.options(|o| o.theme_preference);
            ctx.set_theme(egui::Theme::Light);
            let rgba = self.0.render_ui(size, map_frame_scale(size), draw);
            ctx.set_theme(theme);
            rgba
        }
    }
}

#[cfg(not(feature = "render"))]
mod refused {
    use anyhow::{Result, bail};

    use super::*;

    /// This binary draws nothing: built without the feature `render`.
    pub(crate) enum Painter {}

    /// `WxH`, as the drawing build reads it.
    pub(crate) fn parse_size(text: &str) -> Result<[u32; 2]> {
        let (w, h) = crate::cli::basin::image_size(text)?;
        Ok([w, h])
    }

    impl Painter {
        pub(crate) fn new(_adapter: Option<&str>, what: &str) -> Result<Painter> {
            bail!(
                "--out: this pendubot was built without pictures (the feature `render`), so it cannot draw the {what}; leave out --out (the CSV and JSON outputs work), or build it with the default features"
            )
        }

        pub(crate) fn for_size(adapter: Option<&str>, what: &str, _size: [u32; 2]) -> Result<Painter> {
            Painter::new(adapter, what)
        }

        pub(crate) fn map(&mut self, _: &Map, _: &Scenario, _: &str, _: [u32; 2]) -> Result<Vec<u8>> {
            match *self {}
        }

        pub(crate) fn robustness(
            &mut self,
            _: [u32; 2],
            _: &Protocol,
            _: &str,
            _: &[RunRecord],
            _: &Scores,
        ) -> Result<Vec<u8>> {
            match *self {}
        }

        pub(crate) fn leaderboard(&mut self, _: [u32; 2], _: &Board, _: &[Row], _: &[String]) -> Result<Vec<u8>> {
            match *self {}
        }

        pub(crate) fn replay(&mut self, _: [u32; 2], _: &ReplayReport, _: String, _: f64) -> Result<Vec<u8>> {
            match *self {}
        }

        pub(crate) fn pareto(&mut self, _: [u32; 2], _: &[Protocol], _: &Tuned) -> Result<Vec<u8>> {
            match *self {}
        }
    }
}
