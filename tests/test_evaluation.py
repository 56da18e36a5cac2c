"""The evaluation commands on a real (tiny) leg run: evaluate, report, render, compare, and their errors."""

import csv
import dataclasses
import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import jax
import numpy as np
import pytest

from atsd3_jax import cli
from atsd3_jax.analysis import evaluation, render
from atsd3_jax.config import make_config
from atsd3_jax.training.run import Policy

SECONDS = "0.3"
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def evaluated_run(smoke_leg_run, tmp_path_factory):
    """A copy of the smoke run, evaluated by `atsd3 evaluate` (1 episode x 0.3 s)."""
    path = tmp_path_factory.mktemp("evaluated") / "smoke"
    shutil.copytree(smoke_leg_run[0], path)
    assert cli.main(["evaluate", str(path), "--episodes", "1", "--seconds", SECONDS]) == 0
    return path


def test_evaluate_writes_gait_metrics_and_the_recorded_rollout(evaluated_run, capsys):
    data = json.loads((evaluated_run / "eval" / "gait_metrics.json").read_text())
    for key in ("speed_group", "cycles", "dropped_cycles", "metrics", "mean_cycle_deg", "basics", "run"):
        assert key in data
    assert data["speed_group"] == "free" and data["run"]["episodes"] == 1 and data["run"]["variant"] == "AT_SD3"
    assert data["basics"]["episodes"] == 1 and data["basics"]["recorded_s"] == pytest.approx(0.3)
    record, dt = evaluation.load_rollout(evaluated_run)
    assert dt == pytest.approx(0.01)
    assert record["angles"].shape == (30, 1, 2, 4) and record["activation"].shape == (30, 1, 22)
    assert record["qpos"].shape[:2] == (30, 1) and record["alive"].shape == (30, 1)
    assert np.all((record["activation"] >= 0) & (record["activation"] <= 1))
    # starting upright from the all-zero pose: small angles, the pelvis near its 0.94 m reset height
    assert np.abs(record["angles"][0]).max() < 10 and abs(record["pelvis_height"][0, 0] - 0.94) < 0.05
    assert record["contact"][0, 0].all() and record["grf"][0, 0].sum() > 0.5  # both feet loaded at first


def test_a_shipped_record_holds_the_evaluated_policy_and_nothing_to_train_on(evaluated_run, tmp_path, benchmark_script):
    """benchmarks/ship_record.py: config, metrics (packed, read back the same), gait table and
    policy.msgpack.gz (the acting parameters alone, far smaller than the buffer-less checkpoint),
    which loads without a trainer as the same policy; it refuses to overwrite a record; --slim
    converts an older record (a buffer-less checkpoint) in place to the same policy."""
    from atsd3_jax.agents.sd3 import checkpoint as sd3_checkpoint
    from atsd3_jax.analysis.records import float32_digits
    from atsd3_jax.training.checkpoint import Checkpoints
    from atsd3_jax.training.run import RunDir, load_policy

    ship_record = benchmark_script("ship_record")
    dest = tmp_path / "record"
    step = ship_record.ship(evaluated_run, dest)
    assert {p.name for p in dest.iterdir()} == {"config.yaml", "metrics.jsonl.gz", "gait_metrics.json",
                                                "policy.msgpack.gz", "policy.json"}  # fmt: skip
    assert RunDir(dest).read_config() == RunDir(evaluated_run).read_config()
    assert RunDir(dest).read_metrics() == RunDir(evaluated_run).read_metrics()
    shipped, evaluated = (json.loads((d / "gait_metrics.json").read_text()) for d in (dest, evaluated_run / "eval"))
    assert "cycle_list" in evaluated and "cycle_list" not in shipped  # the tables kept, the per-cycle ranges not
    assert shipped["metrics"] == float32_digits(evaluated["metrics"])
    assert json.loads((dest / "policy.json").read_text())["checkpoint"] == step
    checkpoint_bytes = sum(
        p.stat().st_size for p in (evaluated_run / "checkpoints" / str(step)).rglob("*") if p.is_file()
    )
    assert (dest / "policy.msgpack.gz").stat().st_size < checkpoint_bytes / 2

    def same_actions(a, b):
        obs = np.asarray(jax.random.normal(jax.random.PRNGKey(3), (5, 339)))
        np.testing.assert_array_equal(np.asarray(a(obs)), np.asarray(b(obs)))

    original = load_policy(evaluated_run, whole=False)
    same_actions(original, load_policy(dest, whole=False))
    with pytest.raises(SystemExit, match="exists"):
        ship_record.ship(evaluated_run, dest)
    assert not ship_record.pack(evaluated_run) and (evaluated_run / "metrics.jsonl").is_file()  # it holds checkpoints
    older = tmp_path / "older"
    shutil.copytree(evaluated_run, older)
    assert ship_record.slim(older) == step and not (older / "checkpoints").exists()
    same_actions(original, load_policy(older, whole=False))
    # the autoencoder's decoder is not shipped (acting encodes only); a file that holds it (as
    # files written before did) loses it on --slim and acts the same
    policy_file = older / "policy.msgpack.gz"
    assert set(_policy_tree(policy_file)["learner"]["ae_params"]["params"]) == {"encoder"}
    config = RunDir.open(older).read_config()
    with_decoder = dataclasses.replace(config, agent=dataclasses.replace(config.agent, ae_paper_features=True))
    checkpoints = Checkpoints(evaluated_run / "checkpoints", create=False)
    _, learner, pool = sd3_checkpoint.read_acting(config, checkpoints, step)
    checkpoints.close()
    sd3_checkpoint.save_policy(older, with_decoder, learner, pool)
    assert "decoder" in _policy_tree(policy_file)["learner"]["ae_params"]["params"]
    size = policy_file.stat().st_size
    assert ship_record.slim(older) == step and policy_file.stat().st_size < size
    assert set(_policy_tree(policy_file)["learner"]["ae_params"]["params"]) == {"encoder"}
    same_actions(original, load_policy(older, whole=False))


def _policy_tree(path: Path) -> dict:
    import gzip

    from flax import serialization

    return serialization.msgpack_restore(gzip.decompress(path.read_bytes()))


class _Tables(HTMLParser):
    """The data tables of a page: {css class: {"caption", "header", "rows"}} (cell texts)."""

    def __init__(self):
        super().__init__()
        self.tables, self._table, self._cell, self._row = {}, None, None, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table" and "data" in (attrs.get("class") or "").split():
            self._table = {"caption": "", "header": [], "rows": []}
            self.tables[attrs["class"]] = self._table
        elif self._table is not None and tag == "tr":
            self._row = []
        elif self._table is not None and tag in ("td", "th", "caption"):
            self._cell = [tag, ""]

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[1] += data

    def handle_endtag(self, tag):
        if self._table is None:
            return
        if tag == "caption":
            self._table["caption"], self._cell = self._cell[1], None
        elif tag in ("td", "th") and self._cell is not None:
            self._row.append(self._cell[1])
            self._cell = None
        elif tag == "tr":
            (self._table["header"] if not self._table["header"] else self._table["rows"]).append(self._row)
            if len(self._table["header"]) == 1 and isinstance(self._table["header"][0], list):
                self._table["header"] = self._table["header"][0]
        elif tag == "table":
            self._table = None


def _tables(page: str) -> dict:
    parser = _Tables()
    parser.feed(page)
    return parser.tables


def _check_report_tables(tables: dict) -> None:
    gait = tables["data gait"]
    assert gait["header"][3:] == ["Hip Ad/Abduction", "Hip Flex/Extension", "Knee", "Ankle"]
    assert len(gait["rows"]) == 20 and all(len(r) == 7 for r in gait["rows"])  # 4 leg blocks x 5 metrics
    assert [r[0] for r in gait["rows"][::5]] == ["right leg", "left leg", "mean (both legs' cycles)",
                                                 "mean of the two legs' figures"]  # fmt: skip
    assert "units of the normative SD" in gait["caption"] and "Schwartz et al. 2008" in gait["caption"]
    summary = tables["data summary"]
    assert summary["header"][0] == "group" and len(summary["rows"]) == 1 and summary["rows"][0][0] == "AT_SD3"
    assert tables["data basics"]["rows"][0][0] == "episodes"


def test_report_is_one_self_contained_page(evaluated_run):
    assert cli.main(["report", str(evaluated_run)]) == 0
    page = (evaluated_run / "report.html").read_text()
    for words in ("AT_SD3 on l2m2019", "Hip Ad/Abduction", "RMSE (SD)", "Speed", "compile_s", "agent.attention"):
        assert words in page
    assert page.count("data:image/png;base64,") >= 4  # curves, reward terms, joints, muscles
    assert 'src="http' not in page and "src='http" not in page
    tables = _tables(page)
    _check_report_tables(tables)
    # the CSV copies next to the page hold the same cells, and the page links them as data URIs
    for name in ("gait", "summary"):
        rows = list(csv.reader((evaluated_run / f"report_{name}.csv").open()))
        assert rows == [tables[f"data {name}"]["header"], *tables[f"data {name}"]["rows"]]
        assert f"download='report_{name}.csv' href='data:text/csv;base64," in page


def test_the_report_renders_in_a_headless_browser(evaluated_run, tmp_path):
    """Chromium (Debian's package; skipped where it is not installed) loads the page and its DOM
    holds the same tables; a screenshot of it is not blank."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if browser is None:
        pytest.skip("no Chromium here (Debian: apt install chromium)")
    page = evaluated_run / "report.html"
    if not page.is_file():
        assert cli.main(["report", str(evaluated_run)]) == 0
    flags = ["--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run([browser, *flags, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    _check_report_tables(_tables(dom.stdout))
    shot = tmp_path / "report.png"
    subprocess.run([browser, *flags, f"--screenshot={shot}", "--window-size=1100,1400", page.as_uri()],
                   capture_output=True, timeout=120, check=True)  # fmt: skip
    from PIL import Image

    image = np.asarray(Image.open(shot).convert("L"), np.float32)
    assert image.shape[0] >= 1000 and image.std() > 5


def test_render_writes_a_video_of_the_rollout(evaluated_run, tmp_path):
    import os

    import imageio_ffmpeg

    backend = os.environ.get("MUJOCO_GL", "egl")
    if not render.probe_backend(backend):
        pytest.skip(f"no offscreen OpenGL here (MUJOCO_GL={backend}): {render.INSTALL_HINT}")

    out = tmp_path / "walk.mp4"
    assert cli.main(["render", str(evaluated_run), "--seconds", SECONDS, "--out", str(out), "--fps", "50",
                     "--width", "160", "--height", "120"]) == 0  # fmt: skip
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8) for f in reader]
    assert meta["size"] == (160, 120) and 1 <= len(frames) <= 15  # 0.3 s at 50 fps, or up to a fall
    assert frames[0].std() > 5  # not a blank image


def test_muscle_colours_follow_activation():
    colours = render.activation_colors(np.array([0.0, 0.5, 1.0]))
    assert colours[0, 2] > colours[0, 0] and colours[2, 0] > colours[2, 2]  # blue at rest, red when active
    assert colours.shape == (3, 4) and np.all(colours[:, 3] == 1.0)


def test_no_gl_backend_says_how_to_install_one(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(render, "BACKENDS", ("no-such-backend",))
    with pytest.raises(render.RenderError, match="apt install libegl1"):
        render.choose_gl_backend()


def test_evaluation_refuses_an_env_without_gait(capsys):
    policy = Policy(make_config({"env_name": "pendulum"}), None, None)
    with pytest.raises(evaluation.EvaluationError, match="needs the l2m2019 env"):
        evaluation.gait_env(policy)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["evaluate", "no/such/run"], ["no/such/run"]),
        (["report", "no/such/run"], ["no/such/run"]),
        (["compare", "no/such/run", "--out", "x"], ["no/such/run"]),
    ],
)
def test_bad_evaluation_arguments_fail_in_one_line(argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("atsd3: error:") and len(err.strip().splitlines()) == 1
    assert all(w in err for w in words), err
    assert not (tmp_path / "x").exists()


def test_an_episode_return_counts_its_alive_steps_alone():
    """The rollout goes on after a fall; what the body does then (here: NaN, as a 3-D leg lying on the
    ground gave in Fig. 8's SD3 run) is not the episode's return."""
    reward = np.array([[1.0, 2.0], [1.0, np.nan], [np.nan, 3.0]])
    alive = np.array([[True, True], [True, False], [False, False]])
    assert evaluation.episode_returns({"reward": reward, "alive": alive}) == [2.0, 2.0]
