"""The report's data tables: the paper's Tables 3-4 and the returns as HTML tables with the best
values marked, and their CSV copies (the page itself: tests/test_evaluation.py)."""

import csv
import io

import pytest

from atsd3_jax.analysis import gait, report

JOINTS = gait.TABLE_JOINTS


def _analysis():
    """Right leg: hip flexion best (lowest error, most within 1 SD); left: ankle; no pooled cycles."""

    def leg(best):
        return {j: {"rmse_sd": 0.5 if j == best else 1.5, "mae_sd": 0.4 if j == best else 1.2,
                    "rmse_deg": 3.0 if j == best else 9.0, "mae_deg": 2.0 if j == best else 7.0,
                    "within_1sd": 0.9 if j == best else 0.4} for j in JOINTS}  # fmt: skip

    return {"speed_group": "free", "dropped_cycles": {"short": 1}, "cycles": {"right": 4, "left": 3, "both": 0},
            "metrics": {"right": leg("hip_flexion"), "left": leg("ankle_dorsiflexion"), "both": None}}  # fmt: skip


def test_gait_table_marks_the_best_joint_of_each_row():
    header, rows, best = report.gait_table(_analysis())
    assert header == ["leg", "gait cycles", "metric", *(gait.JOINT_LABELS[j] for j in JOINTS)]
    assert len(rows) == 4 * len(gait.TABLE_METRICS) and all(len(r) == 7 for r in rows)
    hip, ankle = 3 + JOINTS.index("hip_flexion"), 3 + JOINTS.index("ankle_dorsiflexion")
    metrics = len(gait.TABLE_METRICS)
    legs_mean = {(3 * metrics + i, j) for i in range(metrics) for j in (hip, ankle)}  # tied at the legs' mean
    assert best == {(i, hip) for i in range(metrics)} | {(metrics + i, ankle) for i in range(metrics)} | legs_mean
    assert rows[0][:4] == ["right leg", 4, "RMSE (SD)", "1.50"] and rows[0][hip] == "0.50"
    assert rows[metrics - 1][2] == "within 1 SD (%)" and rows[metrics - 1][hip] == "90"
    assert rows[3 * metrics - 1][3:] == ["-"] * 4  # no pooled cycles: no values, nothing marked
    assert rows[3 * metrics][:4] == ["mean of the two legs' figures", 7, "RMSE (SD)", "1.50"]
    assert rows[3 * metrics][hip] == "1.00"


def test_summary_table_marks_the_highest_returns_across_groups():
    def group(train, evaluation):
        return {"seeds": 3, "env_steps_per_seed": 1000, "wall_min_per_run": [1.0, 2.0, 3.0],
                "final_train_return": {"mean": train, "sd": 1.0}, "final_eval_return": {"mean": evaluation, "sd": 2.0},
                "best_eval_return": {"mean": None, "sd": None}}  # fmt: skip

    header, rows, best = report.summary_table({"SD3": group(5.0, 9.0), "TD3": group(7.0, 3.0)})
    assert len(header) == 7 and rows[0][:4] == ["SD3", 3, "1,000", "1.0/2.0/3.0"]
    assert rows[0][4] == "5.00 ± 1.00" and rows[1][6] == "-"
    assert best == {(1, 4), (0, 5)}
    assert report.summary_table({"SD3": group(5.0, 9.0)})[2] == set()  # one group: nothing to compare


def test_tables_render_as_html_and_csv():
    header, rows, best = report.gait_table(_analysis())
    page = report.html_table(header, rows, "in units of the normative SD", best)
    assert page.count("<tr>") == 1 + len(rows) and page.count("<td class='best'><strong>") == len(best)
    assert "<caption>in units of the normative SD</caption>" in page
    parsed = list(csv.reader(io.StringIO(report.csv_text(header, rows))))
    assert parsed[0] == header and parsed[1] == [str(c) for c in rows[0]] and len(parsed) == 1 + len(rows)
    assert "&lt;b&gt;" in report.html_table(["<b>"], [["x"]])  # cells are escaped


@pytest.mark.parametrize("value", [float("nan"), None])
def test_unknown_values_are_not_marked(value):
    data = _analysis()
    data["metrics"]["right"]["hip_flexion"]["rmse_sd"] = value
    _, rows, best = report.gait_table(data)
    hip = 3 + JOINTS.index("hip_flexion")
    assert (0, hip) not in best and rows[0][hip] == "-"
    assert {(0, j) for j in range(3, 7) if j != hip} <= best  # the three others tie at 1.50
