use super::*;

#[test]
fn even_odd_inside() {
    let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
    assert!(inside(&square, 1.0, 1.0));
    assert!(!inside(&square, 3.0, 1.0));
    assert!(!inside(&square, 1.0, -0.5));
}

#[test]
fn the_writer_reproduces_the_committed_file_and_names_a_difference() {
    let committed = crate::template::HM08_FATPADS_JSON;
    let t = Template::from_json(committed).expect("committed template");
    assert_eq!(to_json_text(&t), committed, "one line per field and handle, byte for byte");
    assert_eq!(first_difference(committed, &t, committed), None);
    let mut moved = t.clone();
    let v = moved.pads[3].vertices.pop().expect("a vertex");
    let text = to_json_text(&moved);
    let diff = first_difference(committed, &moved, &text).expect("a difference");
    assert!(diff.contains(&format!("pad {} vertices", t.pads[3].name)), "{diff}");
    assert!(diff.contains(&format!("1 only in the file, e.g. Some({v})")), "{diff}");
}

#[test]
fn rules_are_checked_when_read() {
    let good = include_str!("../../../../public/templates/hm08/rules.json");
    let r = Rules::from_json(good).expect("committed rules");
    assert_eq!(r.pads.len(), 17);
    for (from, to, says) in [
        ("\"side\": \"L\"", "\"side\": \"R\"", "write the left pad"),
        ("\"schema\": 1", "\"schema\": 2", "schema 2"),
        ("\"pad\": \"noseTip\"", "\"pad\": \"noseTop\"", "noseTop"),
    ] {
        let e = Rules::from_json(&good.replacen(from, to, 1)).expect_err(says);
        assert!(e.to_string().contains(says), "{e}");
    }
}
