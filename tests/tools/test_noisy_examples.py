"""The noisy-examples tool end to end at a small size: instrumental variables within 1e-2 of the ARE
where least squares on the same noisy log is off by more (figures checked, not timed)."""

from tools import noisy_examples


def test_iv_within_1e_2_of_the_ARE_where_least_squares_is_not():
    r = noisy_examples.run(examples=("linear",), seeds=(0,), candidates=("ols", "iv"))
    worst = r["worst_gain_error"]["linear"]
    assert worst["iv"] < 1e-2 < worst["ols"]
    rows = {row["candidate"]: row for row in r["rows"]}
    assert rows["iv"]["converged"] and rows["iv"]["P_rows_error"] < 1e-2 < rows["ols"]["P_rows_error"]
    assert rows["iv"]["per_iteration_s"] > 0
    table = noisy_examples.format_table(r)
    assert len([line for line in table if line.startswith("linear")]) == 2 and "worst gain error" in "\n".join(table)
