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
