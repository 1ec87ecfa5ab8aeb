"""Reading strut logs: every bad input names the file, line and column."""

from __future__ import annotations

import pytest

from hislo.sims.ageing.strut_log import read_strut_log
from hislo.sims.errors import HisloInputError


def test_table_5_1_reads_with_four_measured_points(table_5_1) -> None:
    log = read_strut_log(table_5_1)
    assert list(log.t_h[log.measured]) == [120, 212, 345, 581]
    assert list(log.event[log.measured]) == ["sm", "cm", "cm", "inspect"]


def test_covariates_are_kept(tmp_path) -> None:
    f = tmp_path / "log.csv"
    f.write_text("t_h,event,pi,temp_c\n0,inspect,1.0,20\n40,sm,0.99,25\n")
    log = read_strut_log(f)
    assert list(log.covariates["temp_c"]) == [20.0, 25.0]


BAD = [
    ("", "empty"),
    ("t_h,event,pi\n", "no data rows"),
    ("t_h,event\n1,sm\n", "missing column(s) pi"),
    ("t_h,event,pi\n40,sm,\n30,sm,0.9\n", "line 3, column t_h: 30 comes before 40"),
    ("t_h,event,pi\n-1,sm,0.9\n", "line 2, column t_h"),
    ("t_h,event,pi\nabc,sm,0.9\n", "line 2, column t_h: 'abc' is not a number"),
    ("t_h,event,pi\n40,service,0.9\n", "line 2, column event: unknown event 'service'"),
    ("t_h,event,pi\n40,sm,1.7\n", "line 2, column pi: 1.7 is outside (0, 1.5]"),
    ("t_h,event,pi\n40,sm,0\n", "line 2, column pi: 0 is outside"),
    ("t_h,event,pi\n40,sm,nan\n", "line 2, column pi: nan is outside"),
    ("t_h,event,pi\n40,sm,\n", "no row has a measured pi"),
    ("t_h,event,pi,temp\n40,sm,0.9,warm\n", "line 2, column temp: 'warm' is not a number"),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_logs_name_file_line_and_column(tmp_path, text, message) -> None:
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(HisloInputError) as err:
        read_strut_log(f)
    assert str(f) in str(err.value)
    assert message in str(err.value)


def test_missing_file_is_reported(tmp_path) -> None:
    with pytest.raises(HisloInputError, match="file not found"):
        read_strut_log(tmp_path / "nope.csv")
