"""The lab's trial-log reader on good and bad files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.apps.calibrate.triallog import TrialLog, TrialLogError, log_from_series, read_trial_log, write_trial_log

GOOD = """# bovine liver, 2024-05-02, emissivity setting 0.95
time_s,t_peak_c,d_f_m,r_c
0.00,21.0,0.2412,21.0
0.01,,0.2410,21.1
0.02,21.6,0.2405,nan
"""


def _write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_good_file(tmp_path):
    log = read_trial_log(_write(tmp_path, GOOD))
    assert log.time_s.tolist() == [0.0, 0.01, 0.02]
    assert log.t_peak_c[0] == 21.0 and math.isnan(log.t_peak_c[1]) and log.t_peak_c[2] == 21.6
    assert log.d_f_m.tolist() == [0.2412, 0.2410, 0.2405]
    assert log.r_c is not None and math.isnan(log.r_c[2])
    assert log.duration_s == pytest.approx(0.02)


def test_columns_in_any_order_and_r_optional(tmp_path):
    log = read_trial_log(_write(tmp_path, "d_f_m,time_s,t_peak_c\n0.3,0,20\n0.31,0.5,20.5\n"))
    assert log.r_c is None and log.d_f_m.tolist() == [0.3, 0.31] and log.time_s.tolist() == [0.0, 0.5]


def test_round_trip(tmp_path):
    t = np.arange(5) * 0.01
    log = TrialLog(t, np.array([21.0, np.nan, 22.0, 23.0, 24.5]), np.full(5, 0.25), 21.0 + t, "x")
    back = read_trial_log(write_trial_log(tmp_path / "r.csv", log, comments=("synthetic",)))
    for a, b in ((log.time_s, back.time_s), (log.t_peak_c, back.t_peak_c), (log.d_f_m, back.d_f_m), (log.r_c, back.r_c)):
        np.testing.assert_array_equal(a, b)
    series = {"time_s": t, "t_measured_c": log.t_peak_c, "d_f_actual_m": log.d_f_m, "reference_c": log.r_c}
    np.testing.assert_array_equal(log_from_series(series).t_peak_c, log.t_peak_c)


@pytest.mark.parametrize("text, line, column, words", [
    ("time_s,t_peak_c,d_f_m\n0,20,0.3\n0.1,abc,0.3\n", 3, "t_peak_c", "'abc' is not a number"),
    ("time_s,t_peak_c,d_f_m\n0,20,0.3\n0.1,20,\n", 3, "d_f_m", "empty cell"),
    ("time_s,t_peak_c,d_f_m\n0,20,0.3\n0,21,0.3\n", 3, "time_s", "not after"),
    ("time_s,t_peak_c,d_f_m\n0,20,0.3\n0.1,20,-0.3\n", 3, "d_f_m", "outside"),
    ("time_s,t_peak_c,d_f_m\n0,20,0.3\n0.1,900,0.3\n", 3, "t_peak_c", "outside"),
    ("# note\ntime_s,t_peak,d_f_m\n0,20,0.3\n", 2, "t_peak", "unknown column"),
    ("time_s,d_f_m\n0,0.3\n0.1,0.3\n", 1, "t_peak_c", "required column"),
    ("time_s,t_peak_c,d_f_m\n0,20,0.3\n0.1,20\n", 3, None, "2 cells, the header has 3"),
    ("time_s,t_peak_c,d_f_m\n0,20,0.3\n0.1,inf,0.3\n", 3, "t_peak_c", "not finite"),
])
def test_bad_file_names_line_and_column(tmp_path, text, line, column, words):
    p = _write(tmp_path, text)
    with pytest.raises(TrialLogError) as info:
        read_trial_log(p)
    err = info.value
    assert (err.line, err.column) == (line, column)
    assert words in str(err) and f"line {line}" in str(err) and str(p) in str(err)
    assert isinstance(err, ValueError)


@pytest.mark.parametrize("text, words", [
    ("# only a comment\n", "no header"),
    ("time_s,t_peak_c,d_f_m\n0,20,0.3\n", "fewer than two"),
    ("time_s,t_peak_c,d_f_m\n0,,0.3\n1,,0.3\n", "no value"),
])
def test_bad_whole_file(tmp_path, text, words):
    with pytest.raises(TrialLogError, match=words):
        read_trial_log(_write(tmp_path, text))


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(TrialLogError, match="no such file"):
        read_trial_log(tmp_path / "none.csv")
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(TrialLogError, match="not UTF-8"):
        read_trial_log(p)
