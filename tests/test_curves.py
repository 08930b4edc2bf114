"""pas.curves: validation curves of runs side by side, grouped; bad input is a clear error."""

import csv

import pytest

from pas.eval.curves import main, read_curve
from pas.util import PasError


def write_progress(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, ["update", "global_step", "val_success_rate"])
        w.writeheader()
        w.writerows(rows)


def test_groups_plot_and_median(tmp_path):
    for k in range(3):
        write_progress(tmp_path / f"r{k}.csv", [
            {"update": u, "global_step": 100 * u,
             "val_success_rate": (0.1 * u + 0.05 * k) if u % 2 == 0 else ""}
            for u in range(1, 9)])
    steps, values = read_curve(tmp_path / "r1.csv", "val_success_rate")
    assert steps.tolist() == [200, 400, 600, 800]
    assert values.tolist() == pytest.approx([0.25, 0.45, 0.65, 0.85])
    out = tmp_path / "c.png"
    assert main(["--run", f"a={tmp_path / 'r0.csv'}", "--run", f"a={tmp_path / 'r1.csv'}",
                 "--run", f"b={tmp_path / 'r2.csv'}", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_inputs_are_refused(tmp_path):
    write_progress(tmp_path / "empty.csv", [{"update": 1, "global_step": 10,
                                             "val_success_rate": ""}])
    with pytest.raises(PasError, match="no value"):
        read_curve(tmp_path / "empty.csv", "val_success_rate")
    with pytest.raises(PasError, match="no column"):
        read_curve(tmp_path / "empty.csv", "nope")
    with pytest.raises(PasError, match="cannot read"):
        read_curve(tmp_path / "missing.csv", "val_success_rate")
    with pytest.raises(SystemExit):
        main(["--run", "no-label", "--out", str(tmp_path / "x.png")])
