"""``pps3 export-c``: the generated C99 compiles cleanly and gives the Python model's numbers."""

import shutil
import subprocess

import numpy as np
import pytest

from comparisons.crosscheck.samplers import standard_set
from comparisons.cli.main import main
from pps3_pin.codegen import c as c_export
from pps3_pin.codegen import compiled
from pps3_pin.closed_form import dynamics
from pps3_pin.closed_form import backends as F
from pps3_pin.mechanism.params import Params
from pps3_pin.mechanism.passive import passive_joints
from pps3_pin.mechanism.workspace import workspace_mask

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc)")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]

#: reads n and n samples of 9 doubles (qa, dqa, u) on stdin; writes per sample the three return codes
#: and tau, ddqa (taking u as forces), M, every output pre-filled with 12345 (to see untouched outputs)
DRIVER = r"""
#include <stdio.h>
#include "pps3_dynamics.h"
int main(void)
{
    long n, i;
    int j;
    if (fread(&n, sizeof n, 1, stdin) != 1) return 1;
    for (i = 0; i < n; ++i) {
        double x[9], out[18];
        if (fread(x, sizeof(double), 9, stdin) != 9) return 1;
        for (j = 0; j < 18; ++j) out[j] = 12345.0;
        out[0] = pps3_inverse_dynamics(x, x + 3, x + 6, out + 3);
        out[1] = pps3_forward_dynamics(x, x + 3, x + 6, out + 6);
        out[2] = pps3_mass_matrix(x, out + 9);
        fwrite(out, sizeof(double), 18, stdout);
    }
    return 0;
}
"""


def export(capsys, folder, *flags):
    code = main(["export-c", "--output", str(folder), *flags])
    out, err = capsys.readouterr()
    return code, out, err


def build(folder, extra=()):
    (folder / "driver.c").write_text(DRIVER, encoding="utf-8")
    exe = folder / "driver"
    subprocess.run([CC, *FLAGS, *extra, "-I", str(folder), str(folder / "driver.c"), str(folder / "pps3_dynamics.c"), "-o",
                    str(exe), "-lm"], check=True, capture_output=True, text=True)

    def run(qa, dqa, u):
        x = np.ascontiguousarray(np.concatenate([qa, dqa, u], axis=1), dtype=float)
        data = np.array([len(x)], dtype=np.int64).tobytes() + x.tobytes()
        res = subprocess.run([str(exe)], input=data, capture_output=True, check=True)
        y = np.frombuffer(res.stdout, dtype=float).reshape(-1, 18)
        return y[:, :3].astype(int), y[:, 3:6], y[:, 6:9], y[:, 9:].reshape(-1, 3, 3)

    return run


@pytest.fixture(scope="module")
def paper_c(tmp_path_factory):
    folder = tmp_path_factory.mktemp("c")
    c_export.write(Params.paper(), folder / "out")
    return folder / "out"


def test_exactly_two_files_new_or_empty_folder_only(tmp_path, capsys):
    code, _, _ = export(capsys, tmp_path / "new")
    assert code == 0 and sorted(p.name for p in (tmp_path / "new").iterdir()) == sorted(c_export.FILES)
    (tmp_path / "empty").mkdir()
    assert export(capsys, tmp_path / "empty")[0] == 0 and len(list((tmp_path / "empty").iterdir())) == 2
    for bad, msg in ((tmp_path / "new", "is not empty"), (tmp_path / "new" / "pps3_dynamics.h", "not a folder"),
                     (tmp_path / "missing" / "x", "is not an existing folder")):
        code, _, err = export(capsys, bad)
        assert code == 2 and msg in err and err.count("\n") == 1
    assert not (tmp_path / "missing").exists()
    code, _, err = export(capsys, tmp_path / "k", "--stiffness", "-5")
    assert code == 2 and "--stiffness" in err and not (tmp_path / "k").exists()


@needs_cc
def test_header_alone_compiles_and_only_sqrt_from_libm(paper_c, tmp_path):
    h = paper_c / "pps3_dynamics.h"
    subprocess.run([CC, *FLAGS, "-pedantic", "-fsyntax-only", "-x", "c", str(h)], check=True, capture_output=True)
    obj = tmp_path / "pps3_dynamics.o"
    subprocess.run([CC, *FLAGS, "-pedantic", "-c", str(paper_c / "pps3_dynamics.c"), "-o", str(obj)], check=True)
    if shutil.which("nm"):
        undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
        assert set(undefined) - {"U"} <= {"sqrt"}
    text = (paper_c / "pps3_dynamics.c").read_text()
    assert "malloc" not in text and "static double" not in text and "radius_m = 0.064" in text


@needs_cc
def test_c_equals_the_python_model_on_the_workspace(params, paper_c):
    s = standard_set(params, n_uniform=10_000, seed=3)
    assert len(s) >= 10_000 and {"zero-tilt", "edge"} <= set(s.families)
    qa, dqa, ddqa = s.qa, s.dqa, s.ddqa
    run = build(paper_c)
    tau_py = dynamics.inverse_dynamics(qa, dqa, ddqa, params)
    codes, tau, acc, M = run(qa, dqa, ddqa)
    assert (codes == 0).all()
    np.testing.assert_allclose(tau, tau_py, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tau[:200], dynamics.force_terms(qa[:200], dqa[:200], ddqa[:200], params).total,
                               rtol=0, atol=1e-11)
    np.testing.assert_allclose(M, F.mass_matrix(qa, params), rtol=0, atol=1e-14)
    codes, _, acc, _ = run(qa, dqa, tau_py)  # forward dynamics under the inverse dynamics' forces
    np.testing.assert_allclose(acc, dynamics.forward_dynamics(qa, dqa, tau_py, params), rtol=0, atol=1e-11)
    np.testing.assert_allclose(acc, ddqa, rtol=0, atol=1e-9)


@needs_cc
@pytest.mark.skipif(not compiled.available(), reason=f"compiled path not in use: {compiled.status()}")
def test_export_and_extension_are_one_program(params, paper_c):
    """The export (constants as literals) and the extension (constants read from an array) are the same trace
    of the kernel: without multiply-add contraction (the extension's build flag) they give the same numbers."""
    s = standard_set(params, n_uniform=2000, seed=5)
    run = build(paper_c, ["-ffp-contract=off"])
    codes, tau, _, M = run(s.qa, s.dqa, s.ddqa)
    _, _, acc, _ = run(s.qa, s.dqa, tau)
    assert (codes == 0).all()
    np.testing.assert_array_equal(tau, F.inverse_dynamics(s.qa, s.dqa, s.ddqa, params))
    np.testing.assert_array_equal(acc, F.forward_dynamics(s.qa, s.dqa, tau, params))
    np.testing.assert_array_equal(M, F.mass_matrix(s.qa, params))


@needs_cc
def test_codes_outside_the_workspace_and_inclusive_stroke(params, paper_c):
    run = build(paper_c)
    lo, hi = params.active_stroke
    eps = 1e-12
    qa = np.array([[lo, lo, lo], [hi, hi, hi], [lo, hi, hi], [0.01, 0.01, hi + eps], [lo - eps, 0.01, 0.01],
                   [np.nan, 0.01, 0.01], [0.01, np.inf, 0.01]])
    v = np.full_like(qa, 0.01)
    codes, tau, acc, M = run(qa, v, v)
    expect_inside = workspace_mask(qa, params)
    assert expect_inside.tolist()[:3] == [True, True, True]
    assert codes[:, 0].tolist() == [0, 0, 0, 3, 3, 1, 1] and (codes == codes[:, :1]).all()
    bad = codes[:, 0] != 0
    assert (tau[bad] == 12345.0).all() and (acc[bad] == 12345.0).all() and (M[bad] == 12345.0).all()
    assert np.isfinite(tau[~bad]).all() and not (tau[~bad] == 12345.0).any()
    v2 = v.copy()
    v2[0, 1] = np.nan  # a non-finite rate is refused too
    assert run(qa[:1], v2[:1], v[:1])[0][0].tolist() == [1, 1, 0]


@needs_cc
def test_params_and_stiffness_flags(tmp_path, capsys, params):
    wide = params.replace(active_stroke=np.array([0.0, 0.2]), passive_range=np.array([-0.001, 0.001]), r=0.07)
    pfile = tmp_path / "wide.toml"
    pfile.write_text(wide.to_toml(), encoding="utf-8")
    assert export(capsys, tmp_path / "c", "--params", str(pfile), "--stiffness", "2500")[0] == 0
    p = wide.with_stiffness(2500.0)
    run = build(tmp_path / "c")
    rng = np.random.default_rng(5)
    near = rng.uniform(0.01, 0.19, (1500, 1)) + rng.uniform(-0.004, 0.004, (1500, 3))  # mostly inside
    qa = np.concatenate([near, rng.uniform(0.0, 0.2, (1500, 3))])  # mostly out of reach
    dqa, ddqa = rng.uniform(-0.05, 0.05, qa.shape), rng.uniform(-1, 1, qa.shape)
    codes, tau, acc, M = run(qa, dqa, ddqa)
    inside = workspace_mask(qa, p)
    assert 100 < inside.sum() < len(qa) and (inside == (codes[:, 0] == 0)).all() and (codes == codes[:, :1]).all()
    assert (tau[~inside] == 12345.0).all() and (acc[~inside] == 12345.0).all() and (M[~inside] == 12345.0).all()
    np.testing.assert_allclose(tau[inside], dynamics.inverse_dynamics(qa[inside], dqa[inside], ddqa[inside], p),
                               rtol=0, atol=1e-12)
    u = np.hypot((qa[:, 1] - qa[:, 2]) / (np.sqrt(3.0) * p.r), (qa[:, 1] + qa[:, 2] - 2 * qa[:, 0]) / (3.0 * p.r))
    assert set(codes[u >= 1.0, 0].tolist()) == {2}  # out of reach
    qp = passive_joints(np.where((u < 1.0)[:, None], qa, 0.0), p)
    far = (u < 1.0) & (np.abs(qp) > 0.001).any(axis=1)
    assert far.sum() > 10 and set(codes[far, 0].tolist()) == {4}  # flexure range
