"""The human-editable source of the HM08 fat pad template (read by make_template.py).

Coordinates are a face chart of the rest HM08 head, in centimetres:
  origin  the midpoint of the two eye-opening centres (base.obj, y 72.82, z 13.40 cm);
  u       arc length around a vertical axis CHART_AXIS_CM behind the origin,
          u = CHART_AXIS_CM * atan2(x, z + CHART_AXIS_CM); u ~ x on the front of the
          face, and the cheek in front of the ear unrolls to u ~ 7-10;
  y       height above the eye line.
Rules are written for the face's LEFT half (+X, u >= 0) only; the right half is the
mirror image (hm08.mirror), so the template is exactly symmetric. Midline pads
(side "M") are the union of their left cell and its mirror.

Each pad: a polygon in (u, y) (its core; the first pad in list order whose polygon
holds a vertex gets it), optional `below`/`above` (which side of a hole's halves the
vertex must be nearer to: "mouth" or "eye"), its cage, its handles and its movable
border. Vertices of the face region that no polygon holds go to the nearest core
(graph distance), then every pad grows `overlap` edge rings into its neighbours.

Landmarks of the rest face (chart cm): eye opening u 2.0-3.9, y -0.35..0.45; brow
y 1.5-2.5; nose tip (0, -3.7); alae u 0.5-1.5, y -3.8..-5.0; mouth slit y -6.7,
corner u 2.2; labiomental fold y ~ -8.3; chin point (0, -10); jaw line y ~ -11 at
the chin rising to ~ -8.5 at the angle (u ~ 9); ear u 10-11.7, y -4.6..0.8.
"""

CHART_AXIS_CM = 6.0

# The face: what the pads together must cover. Everything outside (back of the head,
# ears, neck) is static and belongs to no pad. Left half; the hairline on top, in
# front of the ear, the jaw below. Under the jaw the region also stops
# NECK_CLEARANCE_CM (graph distance) short of the neck cut.
FACE = [(0.0, 8.0), (3.5, 7.8), (6.5, 6.8), (8.8, 5.0), (9.7, 2.0), (9.8, -2.0),
        (9.9, -5.0), (10.6, -6.5), (10.6, -8.8), (9.5, -13.5), (0.0, -13.5)]
NECK_CLEARANCE_CM = 2.0

# Nostril opening (the mesh has closed nostril pits, no holes): the vertices of the
# pit's ceiling, i.e. facing down (normal y < NOSTRIL_NORMAL_Y) inside this box.
# The nostril pad stops at the pit; its vertices next to the pit are its movable border
# (the nostril rim). The pit itself belongs to the nose tip pad.
NOSTRIL_BOX = (0.3, 1.55, -4.45, -3.9)  # u_min, u_max, y_min, y_max
NOSTRIL_NORMAL_Y = -0.75

# Handles: `at` (u, y) snaps to the nearest interior vertex of the pad; `peak` is the
# ARKit face unit whose displacement peaks there (searched over the pad's interior,
# left half); midline handles (u = 0 on an "M" pad) are their own twin, `pair` makes
# an L/R pair on an "M" pad.
PADS = [
    # --- eyes (Rohrich & Pessa: the orbital compartments) ---------------------------
    dict(name="upperEyelid", side="L", cage="upper", above="eye", movable="eye",
         poly=[(1.55, 0.0), (1.7, 0.7), (2.4, 1.05), (3.3, 1.1), (4.1, 0.85), (4.5, 0.3), (4.45, 0.0)],
         handles=[dict(name="inner", at=(2.45, 0.7)), dict(name="outer", peak="eyeBlinkLeft")]),
    dict(name="lowerEyelid", side="L", cage="upper", below="eye", movable="eye",
         poly=[(1.55, 0.05), (4.45, 0.05), (4.5, -0.5), (3.9, -1.1), (2.9, -1.25), (2.0, -1.0), (1.55, -0.6)],
         handles=[dict(name="center", at=(2.9, -0.75))]),
    # --- nose ------------------------------------------------------------------------
    dict(name="nostril", side="L", cage="upper", movable="nostril",
         poly=[(0.55, -3.15), (1.25, -3.2), (1.75, -3.8), (1.8, -4.6), (1.35, -5.1), (0.75, -5.05), (0.45, -4.7)],
         handles=[dict(name="wing", at=(1.5, -4.2))]),
    dict(name="noseTip", side="M", cage="upper",
         poly=[(0.0, -2.7), (0.75, -2.8), (0.95, -3.5), (0.7, -4.5), (0.4, -5.0), (0.0, -5.1)],
         handles=[dict(name="center", at=(0.0, -3.7))]),
    dict(name="nasalDorsum", side="M", cage="upper",
         poly=[(0.0, 2.1), (1.05, 2.1), (1.6, 1.0), (1.75, -0.6), (1.6, -2.4), (1.0, -3.1), (0.0, -2.9)],
         handles=[dict(name="bridge", at=(0.0, 0.3)), dict(name="lower", at=(0.0, -1.9))]),
    # --- mouth -----------------------------------------------------------------------
    dict(name="upperLip", side="L", cage="upper", above="mouth", movable="mouth",
         poly=[(0.0, -4.95), (0.7, -5.1), (1.5, -5.2), (2.1, -5.6), (2.8, -6.2), (3.35, -6.75),
               (3.0, -7.1), (2.4, -7.0), (0.0, -7.2)],
         handles=[dict(name="inner", at=(0.55, -6.1)), dict(name="outer", at=(1.45, -6.05)),
                  dict(name="corner", peak="mouthSmileLeft")]),
    dict(name="lowerLip", side="L", cage="lower", below="mouth", movable="mouth",
         poly=[(0.0, -6.2), (2.4, -6.2), (3.1, -7.1), (2.6, -7.9), (1.6, -8.3), (0.0, -8.3)],
         handles=[dict(name="inner", at=(0.55, -7.3)), dict(name="outer", at=(1.6, -7.3))]),
    dict(name="nasolabial", side="L", cage="upper",
         poly=[(1.55, -3.3), (2.2, -3.9), (3.4, -4.5), (4.0, -5.5), (4.0, -6.6), (3.5, -7.0),
               (2.9, -6.3), (2.2, -5.5), (1.7, -5.1)],
         handles=[dict(name="upper", at=(2.2, -4.5)), dict(name="lower", at=(3.3, -5.8))]),
    dict(name="chin", side="M", cage="lower",
         poly=[(0.0, -8.2), (1.7, -8.3), (2.6, -8.9), (2.8, -10.4), (2.3, -13.5), (0.0, -13.5)],
         handles=[dict(name="center", at=(0.0, -10.0)), dict(name="lateral", at=(1.6, -9.8), pair=True)]),
    # --- cheeks ----------------------------------------------------------------------
    dict(name="medialCheek", side="L", cage="upper",
         poly=[(1.6, -0.7), (2.2, -1.15), (3.0, -1.3), (3.9, -1.2), (4.2, -2.3), (3.9, -3.6),
               (3.3, -4.4), (2.2, -3.8), (1.6, -3.1)],
         handles=[dict(name="center", at=(2.9, -2.4))]),
    dict(name="lateralOrbital", side="L", cage="upper",
         poly=[(4.2, 0.9), (5.2, 1.35), (6.3, 1.2), (6.9, -0.2), (6.4, -1.6), (5.2, -1.7), (4.4, -1.0), (4.5, 0.0)],
         handles=[dict(name="center", at=(5.5, -0.1))]),
    dict(name="middleCheek", side="L", cage="upper",
         poly=[(3.9, -1.2), (4.6, -1.4), (6.3, -1.7), (7.3, -2.8), (7.4, -6.3), (5.6, -6.6),
               (4.1, -5.6), (3.5, -4.5), (4.1, -3.4)],
         handles=[dict(name="upper", peak="cheekSquintLeft"), dict(name="lower", at=(5.2, -5.5))]),
    dict(name="jowl", side="L", cage="lower",
         poly=[(2.7, -7.3), (3.6, -7.0), (5.6, -6.7), (7.4, -6.4), (8.6, -8.6), (8.0, -13.5),
               (2.7, -13.5), (2.9, -10.4), (2.7, -8.9)],
         handles=[dict(name="front", at=(3.9, -9.2)), dict(name="back", at=(6.4, -8.9))]),
    # --- brow and forehead -----------------------------------------------------------
    dict(name="brow", side="L", cage="upper",
         poly=[(0.9, 1.4), (1.3, 2.9), (3.0, 3.3), (4.6, 3.1), (5.9, 2.2), (5.4, 1.3), (4.2, 0.9),
               (3.0, 1.1), (1.6, 0.9)],
         handles=[dict(name="inner", peak="browInnerUp"), dict(name="middle", peak="browDownLeft"),
                  dict(name="outer", peak="browOuterUpLeft")]),
    dict(name="foreheadCentral", side="M", cage="upper",
         poly=[(0.0, 2.0), (1.2, 2.2), (1.5, 4.5), (1.4, 8.0), (0.0, 8.0)],
         handles=[dict(name="center", at=(0.0, 5.0))]),
    dict(name="foreheadMiddle", side="L", cage="upper",
         poly=[(1.3, 2.8), (3.0, 3.2), (4.7, 3.0), (5.4, 4.5), (5.0, 7.9), (1.4, 8.0), (1.5, 4.5)],
         handles=[dict(name="center", at=(3.2, 5.2))]),
    dict(name="lateralTemporalCheek", side="L", cage="upper",
         poly=[(4.8, 3.0), (5.9, 2.2), (6.3, 1.2), (6.9, -0.2), (7.3, -2.8), (7.4, -6.4), (8.6, -8.6),
               (10.6, -8.8), (10.6, -6.5), (9.9, -5.0), (9.8, -2.0), (9.7, 2.0), (8.8, 5.0), (6.5, 6.8), (5.0, 7.9), (5.4, 4.5)],
         handles=[dict(name="temple", at=(6.8, 3.6)), dict(name="cheek", at=(8.4, -3.0)),
                  dict(name="jaw", at=(8.6, -7.0))]),
]

# Rings of overlap (the paper overlaps pads so their borders blend). A pad's weights
# are 0 on its own border, so with one ring a vertex on one pad's border sat on the
# first ring inside its neighbour, where that weight is nearly 0 too: a static seam
# in all but name (rings in the fits' heat maps). Two rings everywhere, and extra
# ones where the smile and the frown move the skin across pad borders: the mouth
# corner, where upper lip, lower lip, nasolabial, middle cheek and jowl meet.
OVERLAP_RINGS = 2
EXTRA_OVERLAP = {"upperLip": 2, "lowerLip": 1, "nasolabial": 1, "jowl": 1, "middleCheek": 1}

# Checks: pad sizes (vertices, whole pad incl. overlap) must fall in this range.
PAD_SIZE = (12, 900)
