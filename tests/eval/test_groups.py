"""Per-layout and per-split summaries of evaluation records."""
from real2sim.eval.groups import group_result, summarise_groups
from real2sim.eval.report import format_markdown_table, summarise_scenes


def _record(layout, split, recall_hit, dhd_m):
    return {"layout": layout, "split": split, "scene": f"{layout}-{split}",
            "objects": [{"box_iou": 0.8 if recall_hit else 0.0, "volumetric_iou": 0.5,
                         "mask_iou": 0.9}],
            "n_pred": 1, "n_gt": 1, "n_matched": int(recall_hit), "dhd_m": dhd_m,
            "chamfer_m": dhd_m, "ari": 0.9, "fg_ari": 0.8, "error": None,
            "physics": {"passed": True, "max_translation_m": 0.001, "max_rotation_deg": 0.1},
            "total_s": 1.0, "timings_s": {"perception": 0.5}}


def test_groups_split_every_metric_by_layout_and_split():
    records = [_record("clutter", "train", True, 0.01), _record("clutter", "heldout", False, 0.03),
               _record("bin", "train", True, 0.005)]
    groups = summarise_groups(records)
    assert list(groups["layout"]) == ["bin", "clutter"]
    assert groups["layout"]["clutter"]["recall"] == 0.5
    assert groups["layout"]["clutter"]["dhd_m"] == 0.02
    assert groups["split"]["heldout"]["n_scenes"] == 1 and groups["split"]["train"]["recall"] == 1
    result = {"backends": {"geometric": {"summary": summarise_scenes(records), "groups": groups,
                                         "scenes": records}}}
    table = format_markdown_table(group_result(result, "geometric"), row_header="Scenes (n)")
    assert "| Scenes (n) |" in table and "| clutter (2) |" in table
    assert "| held-out objects (1) |" in table and "| all (3) |" in table


def test_summary_gives_the_median_centre_and_yaw_errors_of_the_objects_that_have_them():
    record = _record("sparse", "train", True, 0.01)
    errors = [(0.004, 1.0), (0.006, None), (None, None), (0.030, 12.0), (0.005, 3.0)]
    record["objects"] = [dict(record["objects"][0], center_error_m=c, yaw_error_deg=y)
                         for c, y in errors]
    summary = summarise_scenes([record])
    assert summary["center_error_median_m"] == 0.0055  # missed objects (None) left out
    assert summary["yaw_error_median_deg"] == 3.0
    assert summary["yaw_within_5deg"] == 2 / 3
    table = format_markdown_table({"backends": {"b": {"summary": summary}}})
    assert "| b | 5.5 | 3.0 | 67% |" in table
