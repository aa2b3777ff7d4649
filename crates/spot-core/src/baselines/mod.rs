//! The baselines: per-spot estimators over a cut-out of the frame, and the two
//! baseline methods that feed them from the full-frame detector ([`locators`]).
//!
//! Every estimator here takes an [`ImageView`](crate::image::ImageView) of one
//! spot's neighbourhood (a *cut-out*, usually a sub-view of the frame handed
//! over by a detector), a [`SpotContext`](context::SpotContext) (background estimate, noise, the
//! saturation level) and its own `Params`, and returns positions in the
//! cut-out's **local** coordinates: pixel `(0, 0)` of the cut-out has its centre
//! at `(0, 0)` (see [`crate::geom`]). The caller maps them back to the frame with
//! [`Transform::crop`](crate::geom::Transform::crop). None of them panics: a
//! cut-out without usable signal gives `None` or an error value.
//!
//! | estimator | what | cost | accuracy |
//! |---|---|---|---|
//! | [`centroid()`](centroid::centroid) | intensity-weighted (grey) centroid, background subtracted | one pass | biased (pixel locking, truncation, background error): the baseline |
//! | [`gauss()`](gauss::gauss) / [`GaussFitter`](gauss::GaussFitter) | pixel-integrated 2-D Gaussian least squares (Levenberg–Marquardt), saturated pixels censored | ~5–10 passes | reaches the Cramér–Rao bound for Gaussian spots |
//! | [`radial_symmetry()`](radial_symmetry::radial_symmetry) | Parthasarathy (2012) radial-symmetry centre, non-iterative | two passes | close to the bound for symmetric spots |

pub mod centroid;
pub mod context;
pub mod gauss;
pub mod locators;
pub mod radial_symmetry;
