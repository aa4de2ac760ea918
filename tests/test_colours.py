"""engine.colours: the schemes against ColorBrewer's published values, and every scale-division
method of the report's section 5.3.7 against breaks worked out by hand."""

import math

import pytest

from engine.colours import CREDIT, SCHEMES, classify, fmt
from engine.errors import InputError

# ColorBrewer 2.0's colorbrewer_schemes.js (Brewer, Pennsylvania State University), typed from
# the published table, so that a wrong copy in palettable or a wrong slice here is caught.
PUBLISHED = {
    "PuOr9": "#b35806 #e08214 #fdb863 #fee0b6 #f7f7f7 #d8daeb #b2abd2 #8073ac #542788",
    "PuOr11": "#7f3b08 #b35806 #e08214 #fdb863 #fee0b6 #f7f7f7 #d8daeb #b2abd2 #8073ac #542788 #2d004b",
    "BrBG9": "#8c510a #bf812d #dfc27d #f6e8c3 #f5f5f5 #c7eae5 #80cdc1 #35978f #01665e",
    "BrBG11": "#543005 #8c510a #bf812d #dfc27d #f6e8c3 #f5f5f5 #c7eae5 #80cdc1 #35978f #01665e #003c30",
    # Set1's red, yellow, green: the saturated colours 5.3.4 asks for
    "red_green": "#e41a1c #4daf4a",
    "traffic_light": "#e41a1c #ffff33 #4daf4a",
    "black_white": "#ffffff #000000",
}


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_scheme_colours_are_colorbrewers(name):
    assert [c.lower() for c in SCHEMES[name].colours] == PUBLISHED[name].split()


def test_every_brewer_scheme_carries_the_credit_line():
    assert "www.ColorBrewer.org by Cynthia A. Brewer, Geography, Pennsylvania State University" in CREDIT
    assert all(SCHEMES[s].credit == CREDIT for s in PUBLISHED if s != "black_white")
    assert SCHEMES["black_white"].credit is None


def edges(c):
    return [(k.index, k.lower, k.upper) for k in c.classes]


def close(a, b):
    return all(
        x[0] == y[0]
        and (x[1] is None) == (y[1] is None)
        and (x[2] is None) == (y[2] is None)
        and (x[1] is None or math.isclose(x[1], y[1], abs_tol=1e-9))
        and (x[2] is None or math.isclose(x[2], y[2], abs_tol=1e-9))
        for x, y in zip(a, b)
    ) and len(a) == len(b)


def test_equal_diverging_is_centred_and_cut_where_the_data_end():
    # M = max(4.5, 2) = 4.5; w = 2 M / 9 = 1; edges -4.5 .. 4.5 in steps of 1; data reach -4.5 .. 2
    c = classify([-4.5, -1, 0, 0.4, 0.5, 2], "equal", "PuOr9")
    assert close(
        edges(c),
        [
            (0, -4.5, -3.5),
            (1, -3.5, -2.5),
            (2, -2.5, -1.5),
            (3, -1.5, -0.5),
            (4, -0.5, 0.5),
            (5, 0.5, 1.5),
            (6, 1.5, 2.5),
        ],
    )
    assert c.class_of == [0, 3, 4, 4, 5, 6]  # [lower, upper): 0.5 opens class 5
    assert c.centre == 0 and c.colour_of[2] == "#F7F7F7"


def test_equal_over_the_potential_range():
    # range -100..100 % with 11 classes: w = 200 / 11; the centre class is +-9.0909
    c = classify([-5, 30], "equal", "BrBG11", value_range=(-100, 100))
    w = 200 / 11
    assert len(c.classes) == 11 and math.isclose(c.classes[5].upper, w / 2)
    assert math.isclose(c.classes[0].lower, -100) and math.isclose(c.classes[-1].upper, 100)
    assert c.class_of == [5, 5 + math.floor((30 + w / 2) / w)]  # 30 is in class 7 (27.27 .. 45.45)
    assert c.class_of[1] == 7


def test_one_signed_data_use_the_matching_half():
    # positive only, 0..10, 9 classes: w = 20/9; classes 4..8 (the "9 (5)"), the middle one cut at 0
    c = classify([0, 1, 5, 10], "equal", "PuOr9")
    w = 20 / 9
    assert close(
        edges(c),
        [(4, 0, w / 2), (5, w / 2, 1.5 * w), (6, 1.5 * w, 2.5 * w), (7, 2.5 * w, 3.5 * w), (8, 3.5 * w, 10)],
    )
    # negative only with 11 classes: classes 0..5 (the "11 (6)")
    n = classify([-12, -3, -0.1], "equal", "PuOr11")
    assert [k.index for k in n.classes] == [0, 1, 2, 3, 4, 5] and n.classes[-1].upper == 0
    assert math.isclose(n.classes[0].lower, -12)


def test_equal_centred_at_the_threshold():
    # threshold 50: M = max(50 - 20, 110 - 50) = 60, w = 120 / 9 = 13.33; centre class 43.33 .. 56.67
    c = classify([20, 49, 51, 110], "equal", "PuOr9", threshold=50)
    assert c.centre == 50
    assert math.isclose(c.classes[[k.index for k in c.classes].index(4)].lower, 50 - 60 / 9)
    assert c.class_of[1:3] == [4, 4] and c.class_of[3] == 8


def test_binary_scheme_splits_at_the_centre():
    c = classify([-3, -0.01, 0, 7], "equal", "red_green")
    assert c.class_of == [0, 0, 1, 1] and [k.index for k in c.classes] == [0, 1]
    assert classify([1, 2, 3], "equal", "black_white", threshold=2).class_of == [0, 1, 1]


def test_clamped_range_has_open_end_classes():
    # range -7..7, 9 colours: 7 inner classes of w = 14 / 7 = 2, and < -7, >= 7
    c = classify([-30, -7, -2, 0, 6.9, 7, 99], "clamped", "PuOr9", value_range=(-7, 7))
    assert close(
        edges(c),
        [
            (0, None, -7),
            (1, -7, -5),
            (2, -5, -3),
            (3, -3, -1),
            (4, -1, 1),
            (5, 1, 3),
            (6, 3, 5),
            (7, 5, 7),
            (8, 7, None),
        ],
    )
    assert c.class_of == [0, 1, 3, 4, 7, 8, 8]
    assert c.classes[0].label == "< -7" and c.classes[-1].label == ">= 7"


def test_clamped_asymmetric_range_is_divided_symmetrically_around_the_centre():
    # -2..10: M = 10, w = 20 / 7; the classes below -2 are cut off because nothing reaches them
    c = classify([-2, 3, 11], "clamped", "PuOr9", value_range=(-2, 10))
    w = 20 / 7
    assert c.classes[0].index == 3 and math.isclose(c.classes[0].lower, -1.5 * w)
    assert c.classes[-1].index == 8 and c.classes[-1].upper is None and math.isclose(c.classes[-1].lower, 10)


def test_standard_deviations_around_the_mean():
    # 2, 4, 4, 4, 5, 5, 7, 9: mean 5, population SD 2; inner edges 5 + (i - 4.5) * 2
    data = [2, 4, 4, 4, 5, 5, 7, 9]
    c = classify(data, "sd", "PuOr9")
    assert c.centre == 5
    by_index = {k.index: (k.lower, k.upper) for k in c.classes}
    assert (
        by_index[4] == (4, 6) and by_index[3] == (2, 4) and by_index[5] == (6, 8) and by_index[6] == (8, 10)
    )
    assert c.class_of == [3, 4, 4, 4, 4, 4, 5, 6]
    # half an SD per class
    h = classify(data, "sd", "PuOr9", step=0.5)
    assert {k.index: (k.lower, k.upper) for k in h.classes}[4] == (4.5, 5.5)
    assert h.class_of[0] == 1  # (2 - 5) / 1 = -3 SD-steps: class 4 - 3


def test_percentiles_around_the_median():
    # 1..9 with 9 classes: equal counts, one value each; edges at the 11.1th, 22.2th ... percentiles
    c = classify(list(range(1, 10)), "percentile", "PuOr9")
    assert c.centre == 5 and c.class_of == list(range(9))
    assert math.isclose(c.classes[4].lower, 1 + 8 * 4 / 9) and math.isclose(c.classes[4].upper, 1 + 8 * 5 / 9)
    assert c.classes[0].lower is None and c.classes[-1].upper is None
    # 10-point steps: edges at percentiles 15, 25, ..., 85 of 0..100 are 15, 25, ..., 85
    d = classify(list(range(0, 101)), "percentile", "PuOr9", step=10)
    assert [k.upper for k in d.classes[:-1]] == [15, 25, 35, 45, 55, 65, 75, 85]


def test_equal_classes_of_damage():
    # damage x^2 over 0..10 (one-signed): damage edges 0 + (i - 4.5) * 200/9; x = sqrt(edge)
    c = classify([0, 2, 5, 10], "damage", "PuOr9", function="x**2")
    w = 200 / 9
    expect = [(4, 0, math.sqrt(w / 2))] + [
        (i, math.sqrt((i - 4.5) * w), math.sqrt((i - 3.5) * w)) for i in range(5, 9)
    ]
    assert close(edges(c), expect)
    assert math.isclose(c.classes[-1].upper, 10)
    assert c.class_of == [4, 4, 5, 8]  # 5^2 = 25 is in damage class 5 (11.1 .. 33.3)


def test_damage_of_a_saturating_relationship():
    # d = 1 - exp(-x / 50) over -50..150: equal damage classes are narrow near 0, wide at the top
    c = classify([-50, 0, 20, 150], "damage", "BrBG9", function="1 - exp(-x / 50)")
    widths = [k.upper - k.lower for k in c.classes[1:-1]]
    assert all(b > a for a, b in zip(widths, widths[1:]))
    m = max(math.e - 1, 1 - math.exp(-3))  # the larger damage distance from d(0) = 0: the low end's
    by_index = {k.index: k for k in c.classes}
    assert math.isclose(by_index[4].upper, -50 * math.log(1 - m / 9), rel_tol=1e-9)
    assert math.isclose(by_index[0].lower, -50) and math.isclose(c.classes[-1].upper, 150)
    assert c.class_of[1] == 4


def test_manual_breaks_centre_on_the_class_holding_the_threshold():
    # finer classes near the threshold 1 (Fig. 39)
    c = classify([-5, 0.5, 0.95, 1.05, 3, 9], "manual", "PuOr9", breaks=[0, 0.9, 1.1, 2, 5], threshold=1)
    assert [(k.index, k.lower, k.upper) for k in c.classes] == [
        (2, None, 0),
        (3, 0, 0.9),
        (4, 0.9, 1.1),
        (5, 1.1, 2),
        (6, 2, 5),
        (7, 5, None),
    ]
    assert c.class_of == [2, 3, 4, 4, 6, 7]


def test_manual_jump_goes_straight_to_the_extreme_class():
    # Fig. 40: exceeding the threshold 4 changes the class from the middle straight to the extreme
    c = classify([0.5, 2.5, 3.9, 4, 4.01, 40], "manual", "PuOr9", breaks=[1, 2, 3], threshold=4, jump=True)
    assert [(k.index, k.lower, k.upper) for k in c.classes] == [
        (1, None, 1),
        (2, 1, 2),
        (3, 2, 3),
        (4, 3, 4),
        (8, 4, None),
    ]
    assert c.class_of == [1, 3, 4, 4, 8, 8]  # 4 itself has not exceeded it
    b = classify([-9, -1, 0, 3], "manual", "PuOr9", breaks=[0, 2], threshold=-1, jump=True, exceed="below")
    assert b.class_of == [0, 4, 5, 6]


def test_manual_refuses_more_classes_than_the_scheme_has_room_for():
    with pytest.raises(InputError, match="breaks: 5 classes above the centre class; PuOr9 has room for 4"):
        classify([1], "manual", "PuOr9", breaks=[-0.5, 1, 2, 3, 4, 5])


def test_missing_values_get_no_class():
    c = classify([None, 1, float("nan"), -1], "equal", "PuOr9")
    assert c.class_of[0] is None and c.class_of[2] is None and c.colour_of[0] is None
    assert sum(k.count for k in c.classes) == 2


def test_no_spread_is_one_middle_class():
    assert classify([3, 3], "sd", "PuOr9").class_of == [4, 4]
    assert classify([0, 0], "equal", "BrBG11").class_of == [5, 5]


def test_reverse_flips_the_colours_not_the_classes():
    a, b = classify([-1, 1], "equal", "PuOr9"), classify([-1, 1], "equal", "PuOr9", reverse=True)
    assert a.class_of == b.class_of and a.colour_of == b.colour_of[::-1]


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"method": "clamped"}, "range"),
        ({"method": "manual"}, "breaks"),
        ({"method": "manual", "breaks": [2, 1]}, "breaks"),
        ({"method": "manual", "breaks": [1, 5], "threshold": 3, "jump": True}, "breaks"),
        ({"method": "equal", "jump": True}, "jump"),
        ({"method": "damage"}, "function"),
        ({"method": "damage", "function": "__import__('os')"}, "function"),
        ({"method": "damage", "function": "x ** 2"}, "function"),  # not increasing over -1..3
        ({"method": "damage", "function": "9 ** 9 ** 9 + 1 / 0"}, "function"),  # overflows: inf, refused
        ({"method": "sd", "centre": 1}, "centre"),
        ({"method": "percentile", "step": 20}, "step"),
        ({"method": "equal", "step": 2}, "step"),
        ({"method": "equal", "value_range": (3, 1)}, "range"),
        ({"method": "equal", "scheme_id": "viridis"}, "scheme"),
        ({"method": "kmeans"}, "method"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, field):
    with pytest.raises(InputError) as e:
        classify([-1, 0, 3], **kwargs)
    assert e.value.field == field


def test_labels_are_short_and_plain():
    assert [fmt(x) for x in (0, 0.30000000000000004, -4.4444444, 12345.678, 1e-5, 100, -2.5e12)] == [
        "0",
        "0.3",
        "-4.444",
        "12346",
        "0.00001",
        "100",
        "-2.5e+12",
    ]
