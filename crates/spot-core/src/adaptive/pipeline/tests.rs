use super::*;
use crate::adaptive::testutil::{Disc, Rng, render};
use crate::image::Image;

fn disc(x: f64, y: f64, d: f64) -> Disc {
    Disc {
        x,
        y,
        diameter: d,
        edge_sigma: 0.7,
        plateau: 470.0,
    }
}

#[test]
fn single_disc_is_found() {
    let mut rng = Rng::new(1);
    let img: Image<u8> = render(64, 64, &[disc(30.3, 33.8, 10.0)], 20.0, 2.0, 255, &mut rng);
    let mut p = AdaptivePipeline::new(AdaptiveParams::default()).unwrap();
    let mut t = Trace::new();
    let d = p.process(img.view(), None, Some(&mut t)).unwrap();
    assert_eq!(d.spots.len(), 1, "{:?}", t.notes);
    let s = &d.spots[0];
    println!("{s:?}");
    assert!((s.x - 30.3).abs() < 0.05 && (s.y - 33.8).abs() < 0.05, "{s:?}");
}
