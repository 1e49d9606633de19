use super::*;

#[test]
fn srgb_encoding_matches_reference_points() {
    // Reference values of the sRGB curve: 0.5 linear is 0.7354 encoded, 0.0031308 the knee.
    assert!((linear_to_srgb(0.5) - 0.735_356_9).abs() < 1e-6);
    assert!((linear_to_srgb(0.0031308) - 0.040_45).abs() < 1e-5);
    assert_eq!(linear_to_srgb(-1.0), 0.0);
    // 1.055 − 0.055 is 1 up to rounding.
    assert!((linear_to_srgb(2.0) - 1.0).abs() < 1e-12);
}

#[test]
fn the_write_runs_cover_every_touched_index_and_split_at_gaps() {
    assert!(runs(&[], 4).is_empty());
    assert_eq!(runs(&[3], 4), vec![(3, 4)]);
    // 0..3 and 5 are within the gap; 10 is 4 past 5's run's end: a run of its own.
    assert_eq!(runs(&[0, 1, 2, 5, 10, 11], 4), vec![(0, 6), (10, 12)]);
    let touched: Vec<u32> =
        (0..500).map(|i| i * i % 997).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let spans = runs(&touched, WRITE_GAP);
    for &i in &touched {
        assert!(spans.iter().any(|&(lo, hi)| (lo..hi).contains(&(i as usize))), "{i} written");
    }
    assert!(spans.windows(2).all(|w| w[1].0 >= w[0].1 + WRITE_GAP), "runs {WRITE_GAP} apart at least");
}
