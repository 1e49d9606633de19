//! The fat pad template file's text (one line per pad field and per handle) and the
//! first difference between a committed file and a generated one, in words.

use crate::template::{CageSide, Side, Template};

use super::Set;

/// The template file's text: one line per pad field and per handle, so diffs stay readable.
pub fn to_json_text(t: &Template) -> String {
    let q = |s: &str| serde_json::to_string(s).unwrap_or_default();
    let list = |v: &[u32]| format!("[{}]", v.iter().map(u32::to_string).collect::<Vec<_>>().join(", "));
    let side = |s: Side| match s {
        Side::L => "L",
        Side::R => "R",
        Side::M => "M",
    };
    let cage = |c: CageSide| match c {
        CageSide::Upper => "upper",
        CageSide::Lower => "lower",
    };
    let mut out = String::from("{\n");
    out += &format!("  \"schema\": {},\n  \"topology\": {},\n", t.schema, q(&t.topology));
    out += &format!("  \"source\": {},\n  \"indices\": {},\n  \"pads\": [\n", q(&t.source), q(&t.indices));
    for (i, p) in t.pads.iter().enumerate() {
        out += "    {\n";
        out += &format!(
            "      \"name\": {}, \"side\": \"{}\", \"cage\": \"{}\",\n",
            q(&p.name),
            side(p.side),
            cage(p.cage)
        );
        out += &format!("      \"vertices\": {},\n", list(&p.vertices));
        out += &format!("      \"movableBorder\": {},\n      \"handles\": [\n", list(&p.movable_border));
        for (j, h) in p.handles.iter().enumerate() {
            let comma = if j + 1 < p.handles.len() { "," } else { "" };
            out += &format!(
                "        {{\"name\": {}, \"vertex\": {}, \"twin\": {}}}{comma}\n",
                q(&h.name),
                h.vertex,
                q(&h.twin)
            );
        }
        out += "      ]\n";
        out += if i + 1 < t.pads.len() { "    },\n" } else { "    }\n" };
    }
    out += "  ]\n}\n";
    out
}

/// The first difference between a committed template and the generated one, in words
/// (`None`: the same text).
pub fn first_difference(committed: &str, generated: &Template, generated_text: &str) -> Option<String> {
    if committed == generated_text {
        return None;
    }
    if let Ok(c) = serde_json::from_str::<Template>(committed) {
        for (i, g) in generated.pads.iter().enumerate() {
            let Some(p) = c.pads.get(i) else {
                return Some(format!(
                    "pad {} is missing (the rules make {} pads)",
                    g.name,
                    generated.pads.len()
                ));
            };
            if p.name != g.name {
                return Some(format!("pad {} is {}, the rules make {} there", i + 1, p.name, g.name));
            }
            for (what, a, b) in [
                ("vertices", &p.vertices, &g.vertices),
                ("movable border", &p.movable_border, &g.movable_border),
            ] {
                if a != b {
                    let (sa, sb): (Set, Set) = (a.iter().copied().collect(), b.iter().copied().collect());
                    let extra = sa.difference(&sb).collect::<Vec<_>>();
                    let missing = sb.difference(&sa).collect::<Vec<_>>();
                    return Some(format!(
                        "pad {} {what}: {} in the file, {} from the rules ({} only in the file, e.g. {:?}; {} only \
                         from the rules, e.g. {:?})",
                        g.name,
                        a.len(),
                        b.len(),
                        extra.len(),
                        extra.first(),
                        missing.len(),
                        missing.first()
                    ));
                }
            }
            if p.handles != g.handles || p.side != g.side || p.cage != g.cage {
                return Some(format!("pad {}: side, cage or handles differ from the rules'", g.name));
            }
        }
        if c.pads.len() > generated.pads.len() {
            return Some(format!("pad {} is not made by the rules", c.pads[generated.pads.len()].name));
        }
    }
    let line = committed.lines().zip(generated_text.lines()).position(|(a, b)| a != b);
    Some(match line {
        Some(l) => format!("line {} differs from the generated text", l + 1),
        None => "the file's length differs from the generated text".into(),
    })
}
