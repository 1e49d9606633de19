#!/usr/bin/env python3
"""Flags figures in docs/evaluation.md's prose that its own tables contradict.

The tables are generated (scripts/evaluate/run.sh); the prose around them is
written by hand (scripts/evaluate/evaluation.md.in) and goes stale when the rig
changes. This reads both tables and checks the prose's figures against them:

- a decimal figure right after a table row's name (`jawOpen`, `noseSneer*`,
  AU-12, sadness, cheek puff, ...), at most three words after it or after the
  previous checked figure, must be a cell of that row to the precision written
  (`X → Y`: X is an earlier revision's figure and is not checked; `(GC Y)` after
  several rows must be one of those rows' GC cells);
- a figure written right before row names (`0.69 `mouthClose`, `mouthShrugLower``)
  must be a cell of each of them;
- "better than GC on N of the M", the generated summary's counts, "GC fits take
  A–B s", "Fat Pad fits take under B s" and "median X s (max Y s)" must hold for
  the units table.

    python3 tests/evaluation/check_doc.py [docs/evaluation.md]   # exit 1 on a contradiction
    python3 tests/evaluation/check_doc.py --self-test
"""

import re
import sys

HEADLINE_ALIASES = {"AU-2": "AU-2 outer brow raiser", "AU-12": "AU-12 lip corner puller",
                    "sadness": "sadness (AU 1+4+15)", "disgust": "disgust (AU 9+15+16)"}
EXTRA_ALIASES = {"cheek puff": "cheekPuff"}
NUMBER = re.compile(r"(?<![\w.])(\d+\.\d+)(?![\w.]*\d)")


def parse_tables(text):
    """Rows by name (backticks stripped) → list of cells as strings; columns by name."""
    rows, columns = {}, None
    for line in text.splitlines():
        if not line.startswith("|") or line.startswith("|---"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == "expression":
            columns = cells
            continue
        rows[cells[0].strip("`")] = cells
    return rows, columns


def prose_of(text):
    return "\n".join(l for l in text.splitlines() if not l.startswith("|"))


def matches(value_text, cell):
    try:
        c = float(cell)
    except ValueError:
        return False
    decimals = len(value_text.split(".")[1])
    return abs(c - float(value_text)) <= 0.5 * 10 ** -decimals + 1e-12


def mentions(sentence, rows):
    """(start, end, [row names]) of every row mention in the sentence, in order."""
    found = []
    for m in re.finditer(r"`([A-Za-z]+\*?)`", sentence):
        name = m.group(1)
        names = [r for r in rows if r == name or (name.endswith("*") and r.startswith(name[:-1]))]
        if names:
            found.append((m.start(), m.end(), names))
    for alias, row in list(HEADLINE_ALIASES.items()) + list(EXTRA_ALIASES.items()):
        for m in re.finditer(r"(?<![\w-])" + re.escape(alias) + r"(?![\w-])", sentence):
            if row in rows:
                found.append((m.start(), m.end(), [row]))
    return sorted(found)


def words_between(sentence, a, b):
    return len(re.findall(r"[A-Za-z']+", sentence[a:b]))


SKIP_BEFORE = re.compile(r"[<>≤≥−+~±–-]\s*$")
# A figure after these words compares another variant (a tried option, an earlier
# run): not a claim about the table unless it names GC.
QUALIFIERS = re.compile(r"\b(worse|better|from|instead|was|previous|above|below|up to)\b")


def check_sentence(sentence, rows, columns, errors):
    if " = " in sentence:
        return  # a definition (the expressions' recipes), not a result
    ms = mentions(sentence, rows)
    if not ms:
        return
    gc_columns = [i for i, c in enumerate(columns or []) if c.startswith("GC")]
    numbers = list(NUMBER.finditer(sentence))
    # Per checked figure: (end, names, gc mode); the anchors of the following ones.
    checked = []
    inherited = {}
    for i, n in enumerate(numbers):
        value = n.group(1)
        before_text = sentence[max(0, n.start() - 2):n.start()]
        after = sentence[n.end():n.end() + 3]
        if SKIP_BEFORE.search(before_text) or after.lstrip().startswith("–"):
            continue  # a bound, a difference or a range
        if "→" in after:
            # X → Y: Y is this revision's figure for whatever X was said of; X is not checked.
            inherited[i + 1] = i
            continue
        # A figure right before row names belongs to them.
        following = [m for m in ms if m[0] >= n.end()]
        if following and re.fullmatch(r"\s+", sentence[n.end():following[0][0]] or "x"):
            group = [following[0]]
            for m in following[1:]:
                if re.fullmatch(r"[\s,]*(and\s*)?", sentence[group[-1][1]:m[0]]):
                    group.append(m)
                else:
                    break
            for _, _, names in group:
                if not any(matches(value, c) for r in names for c in rows[r][1:]):
                    errors.append(f"{value} before {', '.join(names)}: not in the table ({sentence.strip()[:120]}…)")
            continue
        before = [m for m in ms if m[1] <= n.start()]
        if not before:
            continue
        last = before[-1]
        names, gc_mode, anchor = last[2], False, last[1]
        if i in inherited:
            # Y of X → Y: attributed as X would have been.
            x = numbers[inherited[i]]
            if words_between(sentence, last[1], x.start()) > 3:
                continue
            anchor = n.start()
        elif checked and checked[-1][0] >= last[1]:
            end, prev_names, prev_gc = checked[-1]
            anchor = end
            if re.fullmatch(r"[\s,/]*", sentence[end:n.start()]):
                names, gc_mode = prev_names, prev_gc
        if words_between(sentence, anchor, n.start()) > 3:
            continue
        head = sentence[anchor:n.start()]
        if re.search(r"\bGC\b", head):
            gc_mode = True
        elif QUALIFIERS.search(head):
            continue
        if gc_mode:
            # (GC a, b, c): GC cells of any row mentioned so far in the sentence.
            candidates = [rows[r][k] for m in before for r in m[2] for k in gc_columns if k < len(rows[r])]
        else:
            candidates = [c for r in names for c in rows[r][1:]]
        if not any(matches(value, c) for c in candidates):
            errors.append(f"{value} after {', '.join(names)}: not in the table ({sentence.strip()[:120]}…)")
        checked.append((n.end(), names, gc_mode))


def column(rows, columns, name, moving_only=True):
    k = columns.index(name)
    u = columns.index("unposed")
    out = []
    for r, cells in rows.items():
        if r in HEADLINE_ALIASES.values():
            continue
        try:
            if moving_only and float(cells[u]) < 0.02:
                continue
            out.append(float(cells[k]))
        except ValueError:
            pass
    return out


def check_counts(prose, rows, columns, errors):
    units = {r: c for r, c in rows.items() if r not in HEADLINE_ALIASES.values()}
    k = {name: columns.index(name) for name in columns}
    moving = [c for c in units.values() if float(c[k["unposed"]]) >= 0.02]
    fp, gc, paper = (lambda c: float(c[k["Fat Pad"]])), (lambda c: float(c[k["GC"]])), \
        (lambda c: float(c[k["Fat Pad, paper's rig"]]))
    # A unit whose two cells are equal at the table's precision may count either way
    # (the generated counts compare the unrounded figures): [strict, with ties].
    better = (sum(fp(c) < gc(c) for c in moving), sum(fp(c) <= gc(c) for c in moving))
    half = (sum(fp(c) < 0.5 * gc(c) for c in moving), sum(fp(c) <= 0.5 * gc(c) for c in moving))
    below = (sum(fp(c) < 1.0 for c in moving), sum(fp(c) <= 1.0 for c in moving))
    paper_better = (sum(paper(c) < gc(c) for c in moving), sum(paper(c) <= gc(c) for c in moving))
    paper_half = (sum(paper(c) < 0.5 * gc(c) for c in moving), sum(paper(c) <= 0.5 * gc(c) for c in moving))
    fits = lambda n, r: r[0] <= n <= r[1]
    says = lambda r: f"{r[0]}" if r[0] == r[1] else f"{r[0]}–{r[1]}"
    for m in re.finditer(r"better than GC on (\d+) of the (\d+)", prose):
        if not (fits(int(m.group(1)), better) and int(m.group(2)) == len(moving)):
            errors.append(f"'{m.group(0)}': the table says {says(better)} of {len(moving)}")
    m = re.search(r"Of the (\d+) units, (\d+) move the skin.*?at most half of GC's on \*\*(\d+)\*\*, better than "
                  r"GC's on \*\*(\d+)\*\*, and below 1 mm on \*\*(\d+)\*\*; with the paper's rig, better than "
                  r"GC's on \*\*(\d+)\*\* and at most half on \*\*(\d+)\*\*", prose, re.S)
    if m:
        got = tuple(int(g) for g in m.groups())
        want = ((len(units),) * 2, (len(moving),) * 2, half, better, below, paper_better, paper_half)
        if not all(fits(g, w) for g, w in zip(got, want)):
            errors.append(f"summary counts {got}, the table says {tuple(says(w) for w in want)}")
    for who, col in [("GC", "GC s"), ("Fat Pad", "Fat Pad s")]:
        # Times over every fit the tables show (the headline expressions included).
        times = [float(c[k[col]]) for c in rows.values()]
        for m in re.finditer(who + r" fits take (\d+(?:\.\d+)?)–(\d+(?:\.\d+)?) s", prose):
            lo, hi = float(m.group(1)), float(m.group(2))
            if min(times) < lo or max(times) > hi:
                errors.append(f"'{m.group(0)}': the table's {col} runs {min(times)}–{max(times)} s")
        for m in re.finditer(who + r" fits take under (\d+(?:\.\d+)?) s", prose):
            if max(times) >= float(m.group(1)):
                errors.append(f"'{m.group(0)}': the table's {col} reaches {max(times)} s")
        for m in re.finditer(who + r" median (\d+\.\d+) s \(max (\d+\.\d+) s\)", prose):
            # The generated summary's median is over the units table's rows (evaluate.py).
            ts = sorted(float(c[k[col]]) for c in units.values())
            med = ts[len(ts) // 2] if len(ts) % 2 else 0.5 * (ts[len(ts) // 2 - 1] + ts[len(ts) // 2])
            if not (matches(m.group(1), str(med)) and matches(m.group(2), str(max(ts)))):
                errors.append(f"'{m.group(0)}': the table's {col} has median {med:.3f}, max {max(ts)}")


def check(text):
    rows, columns = parse_tables(text)
    if not rows or not columns:
        return ["no tables found"]
    errors = []
    prose = prose_of(text)
    # Sentences: split at '. ' / ': ' / ';' boundaries but keep "e.g." numbers intact.
    for paragraph in re.split(r"\n\s*\n", prose):
        flat = " ".join(paragraph.split())
        for sentence in re.split(r"(?<=[.;])\s+(?=[A-Z(`*])|;\s+", flat):
            check_sentence(sentence, rows, columns, errors)
    check_counts(prose, rows, columns, errors)
    return errors


def self_test():
    table = ("| expression | unposed | Fat Pad | GC | Fat Pad / GC | Fat Pad, paper's rig | Fat Pad s | GC s |\n"
             "|---|---|---|---|---|---|---|---|\n"
             "| `jawOpen` | 3.220 | 1.603 | 1.773 | 0.90 | 1.374 | 0.074 | 1.96 |\n"
             "| `mouthClose` | 1.856 | 0.752 | 1.091 | 0.69 | 0.615 | 0.079 | 2.21 |\n"
             "| `mouthShrugLower` | 0.253 | 0.176 | 0.252 | 0.70 | 0.167 | 0.032 | 0.33 |\n")
    good = table + "\n`jawOpen` 1.374 (GC 1.773), `mouthClose` 0.615 (GC 1.091); ratios 0.69 `mouthClose`.\n" \
        "AU-12 0.669 → 0.554 mm. GC fits take 0.3–3 s each; Fat Pad fits take under 0.1 s.\n"
    assert check(good) == [], check(good)
    for bad in ["`jawOpen` 1.375 (GC 1.773).", "`mouthClose` 0.615 (GC 1.2).",
                "best 0.69 `mouthClose`, `mouthShrugLower`.", "GC fits take 0.3–2 s each.",
                "Fat Pad fits take under 0.05 s."]:
        errors = check(table + "\n" + bad + "\n")
        assert len(errors) == 1, (bad, errors)
    print("check_doc self-test: stale figures are flagged, current ones pass")


def main():
    if "--self-test" in sys.argv:
        self_test()
        return
    path = sys.argv[1] if len(sys.argv) > 1 else "docs/evaluation.md"
    errors = check(open(path, encoding="utf-8").read())
    for e in errors:
        print(f"{path}: {e}")
    if errors:
        print(f"{path}: {len(errors)} figure(s) in the prose contradict the tables "
              "(edit scripts/evaluate/evaluation.md.in and regenerate)")
        sys.exit(1)
    print(f"{path}: the prose's figures agree with its tables")


if __name__ == "__main__":
    main()
