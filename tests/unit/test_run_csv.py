"""A run's CSV files: rows past a checkpoint dropped on resume, a log from before a new column upgraded."""

from iosg_cli.train.checkpoints import read_rows, truncate_rows, upgrade_header, write_rows


def test_a_log_written_before_a_new_column_gains_it_empty_and_keeps_its_rows(tmp_path):
    path = tmp_path / "log.csv"
    write_rows(path, ("iteration", "loss"), [{"iteration": 1, "loss": 0.5}, {"iteration": 2, "loss": 0.25}])
    upgrade_header(path, ("iteration", "loss", "scan_loss"))
    rows = read_rows(path)
    assert path.read_text().splitlines()[0] == "iteration,loss,scan_loss"
    assert [(r["iteration"], r["loss"], r["scan_loss"]) for r in rows] == [("1", "0.5", ""), ("2", "0.25", "")]
    before = path.read_text()
    upgrade_header(path, ("iteration", "loss", "scan_loss"))          # already current: untouched
    assert path.read_text() == before


def test_a_log_with_its_columns_in_another_order_is_rewritten_in_the_current_one(tmp_path):
    path = tmp_path / "log.csv"
    write_rows(path, ("loss", "iteration"), [{"iteration": 1, "loss": 0.5}])
    upgrade_header(path, ("iteration", "loss"))
    assert path.read_text().splitlines() == ["iteration,loss", "1,0.5"]


def test_a_file_with_columns_of_its_own_is_left_as_it_is(tmp_path):
    path = tmp_path / "log.csv"
    write_rows(path, ("iteration", "other"), [{"iteration": 1, "other": "x"}])
    before = path.read_text()
    upgrade_header(path, ("iteration", "loss"))
    assert path.read_text() == before


def test_rows_past_the_checkpoint_are_dropped(tmp_path):
    path = tmp_path / "log.csv"
    write_rows(path, ("iteration",), [{"iteration": k} for k in range(1, 6)])
    truncate_rows(path, ("iteration",), 3)
    assert [r["iteration"] for r in read_rows(path)] == ["1", "2", "3"]
