"""``ddpi-mav example`` as a user runs it: a real subprocess, output parsed back."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are


def cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "ddpi_mav.cli", "example", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_linear_json_is_one_object_matching_an_independent_ARE():
    proc = cli("linear", "--json")
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    A = np.array([[0.0, 1.0], [-5.0, -0.5]])
    Ad = np.array([[0.0, 1.0], [-5.0, 0.0]])
    A_aug = np.block([[A, A - Ad], [np.zeros((2, 2)), Ad]])
    B_aug = np.array([[0.0], [1.0], [0.0], [0.0]])
    P_star = solve_continuous_are(A_aug - 0.005 * np.eye(4), B_aug, np.diag([100.0, 100.0, 0, 0]), np.eye(1))
    K_star = B_aug.T @ P_star
    P, K = np.array(r["P_learned"]), np.array(r["K_learned"])
    assert np.linalg.norm(K - K_star) / np.linalg.norm(K_star) <= 1e-5
    assert np.linalg.norm(P - P_star) / np.linalg.norm(P_star) <= 1e-4
    assert r["iterations"] <= 8 and r["converged"]
    assert r["errors"]["K"] <= 1e-5 and len(r["history"]) == r["iterations"]


def test_linear_text_with_jitter_prints_the_tables():
    proc = cli("linear", "--sample-rate-hz", "100", "--jitter", "0.3")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for text in ("learned P", "ARE P*", "learned K", "ARE K*", "relative errors", "converged after", "jitter +-30 %"):
        assert text in out
    line = next(l for l in out.splitlines() if l.startswith("relative errors"))
    gain_error = float(line.split("=")[1].split()[0])
    assert gain_error <= 2e-4


def test_nonlinear_json_reports_the_closed_loop_error():
    proc = cli("nonlinear", "--json")
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    tr = r["tracking"]
    assert len(tr["t_s"]) == len(tr["e_norm_learned"]) == len(tr["e_norm_pd"])
    assert tr["max_e_after_settle_learned"] <= 0.02 and r["converged"]


@pytest.mark.parametrize("args", [("linear", "--jitter", "1.5"), ("linear", "--sample-rate-hz", "-5"),
                                  ("linear", "--duration-s", "0"), ("quadratic",), ("linear", "--lambda", "nan")])
def test_bad_flags_are_usage_errors(args):
    proc = cli(*args)
    assert proc.returncode == 2 and "usage" in proc.stderr


def test_no_exploration_is_a_one_line_error():
    proc = cli("linear", "--exploration", "0", "--duration-s", "5")
    assert proc.returncode == 1
    assert proc.stderr.count("\n") == 1 and "no exploration" in proc.stderr and "Traceback" not in proc.stderr


def test_noisy_linear_with_instrumental_variables_is_within_1e_2_of_the_ARE():
    proc = cli("linear", "--noise-pos", "1e-3", "--noise-vel", "1e-2", "--estimator", "iv", "--json")
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert r["diagnostics"]["estimator"] == "iv" and r["diagnostics"]["window_samples"] == [20]
    assert r["converged"] and r["errors"]["K"] < 1e-2 and r["noise_vel"] == 0.01
