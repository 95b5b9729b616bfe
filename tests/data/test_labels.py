"""laneintent.data.labels: the one order of class codes used by every array, model and report."""

from laneintent.data.labels import CLASS_NAMES, LCL, LCR, LK


def test_codes_index_the_class_names_in_probability_column_order() -> None:
    # predict_proba columns and confusion rows are indexed by these codes.
    assert (LCL, LK, LCR) == (0, 1, 2)
    assert CLASS_NAMES == ("LCL", "LK", "LCR")
    assert [CLASS_NAMES[c] for c in (LCL, LK, LCR)] == ["LCL", "LK", "LCR"]
