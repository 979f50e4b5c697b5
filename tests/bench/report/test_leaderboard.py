"""The leaderboard: LEADERBOARD.md sorted by J with CIs, raw records, plots, the HTML page (in
headless Chromium when it is installed), the `leaderboard`, `plot` and `render` commands."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from uavbench.bench.report.html import selftest_verdict
from uavbench.bench.results.integrity import Ledger, sign
from uavbench.bench.report.board import PRIVILEGED_LABEL, build_boards
from uavbench.bench.report.leaderboard import render_leaderboard
from uavbench.bench.report.sources import load_records
from uavbench.bench.results.records import RunRecord
from uavbench.bench.results.integrity import results_sha256
from uavbench.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# (agent, privileged, J of each (index, seed)); the random agent's J is the normalisation floor
AGENTS = {
    "tour": (True, [5000.0, 5200.0, 5100.0, 5300.0]),
    "greedy-max-aoi": (True, [6000.0, 6400.0, 6100.0, 6300.0]),
    "learner": (False, [7000.0, 9000.0, 8000.0, 7500.0]),
    "random": (False, [16000.0, 16500.0, 16200.0, 16100.0]),
}
BOUND = 4000.0


def record(agent: str, task_id: str, index: int, seed: int, j: float | None, *, privileged: bool = False,
           status: str = "ok", reason: str = "", n_sensors: int = 120) -> dict:
    """A complete RunRecord as a dict (validated by RunRecord.from_dict)."""
    family, variant = task_id.removeprefix("uavbench/").removesuffix("-v0").partition("-")[::2]
    if not variant:
        family, variant = task_id.removeprefix("uavbench/").removesuffix("-v0"), "v0"
    j_random = 16000.0
    metrics = {k: None for k in ("J", "time_avg_aoi", "time_max_aoi", "moves", "oob_moves", "zero_shot_J",
                                 "adapt_auc", "gap", "normalized")}
    metrics.update(J_bound=BOUND, J_random=j_random)
    curve: list[list[float]] = []
    if status == "ok" and j is not None:
        zero = j * 1.2 if agent == "learner" else j
        curve = [[0, zero], [750, (zero + j) / 2], [1500, j]]
        metrics.update(J=j, time_avg_aoi=j / 25.0 * (n_sensors / 120) ** 0.5, time_max_aoi=j / 12.0, moves=690.0,
                       oob_moves=0.0, zero_shot_J=zero, adapt_auc=(zero + j) / 2, gap=(j - BOUND) / BOUND,
                       normalized=(j_random - j) / (j_random - BOUND))
    run_id = hashlib.sha256(f"{agent}|{task_id}|{index}|{seed}".encode()).hexdigest()[:16]
    rec = {
        "protocol": "uavbench-protocol-v0", "run_id": run_id, "agent": agent, "agent_ref": agent,
        "privileged": privileged, "task_id": task_id, "family": family, "variant": variant, "split": "test",
        "index": index, "seed": seed, "tier": "smoke", "status": status, "reason": reason, "metrics": metrics,
        "curve": curve, "curve_steps_used": [0, 0, 0] if curve else [], "episodes": [],
        "versions": {"uavbench": "0.1.0", "numpy": "2"}, "git_commit": "abc123", "config_hash": run_id * 4,
        "manifest_hash": "m" * 64, "wall_s": 1.0, "pretrain_steps_used": 0, "adapt_steps_used": 0,
        "created_at": "2025-01-01T00:00:00+00:00",
    }
    return RunRecord.from_dict(rec).to_dict()


def paper_records() -> list[dict]:
    out = []
    for agent, (priv, js) in AGENTS.items():
        for k, j in enumerate(js):
            out.append(record(agent, "uavbench/paper-v0", k // 2, k % 2, j, privileged=priv))
    out.append(record("learner", "uavbench/paper-v0", 2, 0, None, status="failed",
                      reason="evaluation (zero-shot): RuntimeError: boom"))
    return out


def density_records() -> list[dict]:
    out = []
    for n in (40, 80):
        for agent, (priv, js) in AGENTS.items():
            for k, j in enumerate(js[:2]):
                out.append(record(agent, f"uavbench/density-n{n}-v0", k, 0, j * n / 60, privileged=priv, n_sensors=n))
    return out


#: The maintainer's signing key of these tests (a real one lives outside every submission folder).
TEST_KEY = b"test-signing-key"


CAPPED = "cgroup v1: at most 4096 MiB for all of the sandbox's processes and its tmpfs files together"


def write_submission(root: Path, name: str, js: list[float], *, key: bytes | None = TEST_KEY,
                     wall_s: float = 1.0, memory: str = CAPPED) -> dict:
    """A submission folder as `submit` leaves it, signed with `key` (None: unsigned); returns its metadata.
    `memory`: what its sandbox's record says of the whole sandbox's memory."""
    folder = root / "submissions" / name
    folder.mkdir(parents=True)
    results = [dict(record("learner", "uavbench/paper-v0", k // 2, k % 2, j), agent_ref="../agent/x.py:X",
                    wall_s=wall_s) for k, j in enumerate(js)]
    meta = {"name": name, "status": "accepted", "results": results, "results_sha256": results_sha256(results),
            "sandbox": {"kind": "bwrap", "enforcement": {"memory": memory}}}
    if key is not None:
        meta["signature"] = sign(meta, key)
    (folder / "metadata.json").write_text(json.dumps(meta))
    return meta


def table_rows(md: str, section: int = 0) -> list[list[str]]:
    """The cells of the main table of one section of a LEADERBOARD.md."""
    block = md.split("\n## ")[1 + section]
    lines = [ln for ln in block.splitlines() if ln.startswith("| ") and not ln.startswith("| #")]
    rows = []
    for ln in lines:
        cells = [c.strip() for c in ln.strip("|").split(" | ")]
        if cells[0].isdigit():
            rows.append(cells)
        else:
            break
    return rows


@pytest.fixture
def board_dir(tmp_path):
    out = tmp_path / "leaderboards"
    write_submission(out, "my-sub", [5500.0, 5600.0, 5550.0, 5650.0])
    paths = render_leaderboard(paper_records() + density_records(), out, key=TEST_KEY)
    return out, paths


def test_markdown_sorted_by_j_with_cis(board_dir):
    out, paths = board_dir
    md = (out / "paper" / "LEADERBOARD.md").read_text()
    rows = table_rows(md)
    assert [r[1] for r in rows] == ["tour", "my-sub (submission) ‡", "greedy-max-aoi", "learner", "random"]
    assert ("- ‡ my-sub (submission): sandbox bwrap; training budget self-reported (counted in the agent's own "
            "process, which the agent controls)") in md
    means = []
    for r in rows:
        m = re.fullmatch(r"([\d.]+) \[([\d.]+), ([\d.]+)\]", r[3])
        assert m, r[3]
        value, low, high = map(float, m.groups())
        assert low <= value <= high
        means.append(value)
    assert means == sorted(means)
    assert means[0] == pytest.approx(sum(AGENTS["tour"][1]) / 4)  # mean over tasks of the per-task means
    tour, sub, greedy, learner, rnd = rows
    assert tour[2] == greedy[2] == PRIVILEGED_LABEL and learner[2] == rnd[2] == sub[2] == "no"
    assert tour[11] == "(best reference)"  # P(improvement) over the best reference (tour)
    assert rnd[11].startswith("0.00") and sub[11].startswith("0.00")
    assert learner[12:] == ["5", "1"]  # 5 runs, 1 failure
    assert "learner: failed: uavbench/paper-v0 test[2] seed 0: evaluation (zero-shot): RuntimeError: boom" in md
    assert "uavbench run --agents greedy-max-aoi learner random tour --tasks uavbench/paper-v0 --tier smoke" in md
    assert "uavbench verify leaderboards/submissions/my-sub" in md
    assert float(learner[7]) > float(learner[3].split()[0])  # zero-shot J above the adapted J


def test_raw_records_plots_and_pages(board_dir):
    out, paths = board_dir
    for rec in paper_records():
        saved = json.loads((out / "paper" / f"{rec['run_id']}.json").read_text())
        assert saved == rec and saved["versions"] and saved["manifest_hash"] and saved["tier"] == "smoke"
    assert not list((out / "paper").glob("*.json"))[0].name.startswith("my-sub")  # submissions stay in their folder
    for name in ("scores_smoke.png", "adaptation_smoke.png", "profile_smoke.png"):
        assert (out / "paper" / name).read_bytes()[:8] == PNG_MAGIC
    assert (out / "density" / "along_smoke.png").read_bytes()[:8] == PNG_MAGIC
    assert not (out / "paper" / "along_smoke.png").exists()  # one variant: no axis
    density = (out / "density" / "LEADERBOARD.md").read_text()
    assert "### Per variant" in density and "`uavbench/density-n40-v0`" in density
    page = (out / "paper" / "index.html").read_text()
    assert 'src="scores_smoke.png"' in page and 'src="adaptation_smoke.png"' in page and 'src="profile_smoke.png"' in page
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", page)  # nothing from the network
    assert page.count('<tr class="reference">') == 4 and page.count('<tr class="submission">') == 1
    assert (out / "index.html").exists() and "paper/index.html" in (out / "index.html").read_text()
    assert set(paths) >= {out / "paper" / "LEADERBOARD.md", out / "paper" / "index.html", out / "README.md"}


def test_keep_existing_and_replace(tmp_path):
    out = tmp_path / "lb"
    recs = paper_records()
    render_leaderboard(recs, out)
    render_leaderboard(recs[:4], out)  # keep_existing: the other records stay
    assert len(load_records(out)) == len(recs)
    render_leaderboard(recs[:4], out, keep_existing=False)  # the source is the whole truth
    assert sorted(r["run_id"] for r in load_records(out)) == sorted(r["run_id"] for r in recs[:4])
    boards = build_boards(load_records(out))
    assert [row.agent for row in boards["paper"][0].rows] == ["tour"]


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


@pytest.mark.skipif(_chromium() is None, reason="chromium is not installed (apt-get install chromium)")
def test_html_in_headless_chromium(board_dir, tmp_path):
    out, _ = board_dir
    page = (out / "paper" / "index.html").resolve()
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'chrome'}"]
    shot = tmp_path / "page.png"
    subprocess.run([_chromium(), *flags, "--window-size=1400,1800", f"--screenshot={shot}", page.as_uri()],
                   check=True, capture_output=True, timeout=90)
    assert shot.read_bytes()[:8] == PNG_MAGIC and shot.stat().st_size > 20_000
    dom = subprocess.run([_chromium(), *flags, "--dump-dom", page.as_uri() + "#selftest"],
                         check=True, capture_output=True, text=True, timeout=90).stdout
    verdict = selftest_verdict(dom)
    assert verdict is not None, dom[-2000:]
    assert verdict["ok"], verdict
    assert verdict["rows"] == [5] and verdict["checks"][0]["click_descending"]
    assert 'data-status="pass"' in dom and dom.count("<tr class=") == 5
    plain = subprocess.run([_chromium(), *flags, "--dump-dom", page.as_uri()],
                           check=True, capture_output=True, text=True, timeout=90).stdout
    assert selftest_verdict(plain) is None  # the hook only runs on #selftest


def test_leaderboard_and_plot_commands(tmp_path, capsys):
    src = tmp_path / "runs.json"
    src.write_text(json.dumps(paper_records() + density_records()))
    out = tmp_path / "lb"
    assert main(["leaderboard", "--store", str(src), "--out", str(out), "--no-html"]) == 0
    assert (out / "paper" / "LEADERBOARD.md").exists() and not (out / "paper" / "index.html").exists()
    assert main(["leaderboard", "--store", str(src), "--out", str(out), "--no-html", "--family", "paper"]) == 0
    assert "[density](density/LEADERBOARD.md)" in (out / "README.md").read_text()  # one family re-rendered, all listed
    plots = tmp_path / "plots"
    assert main(["plot", "--store", str(src), "--out", str(plots), "--family", "density"]) == 0
    assert sorted(p.name for p in (plots / "density").iterdir()) == [
        "adaptation_smoke.png", "along_smoke.png", "profile_smoke.png", "scores_smoke.png"]
    assert "along_smoke.png" in capsys.readouterr().out


def test_render_command_writes_gif_and_png(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "render"
    assert main(["render", "random", "--task", "uavbench/grid-10x10-v0", "--out", str(out), "--max-frames", "4",
                 "--no-mp4"]) == 0
    gif, = out.glob("*.gif")
    png, = out.glob("*.png")
    with Image.open(gif) as im:
        assert im.n_frames >= 3
    assert png.read_bytes()[:8] == PNG_MAGIC
    assert "J = " in capsys.readouterr().out


def test_a_training_note_marks_the_agent_and_is_explained_under_the_table(tmp_path):
    note = "imitation start: DAgger on the greedy rule, then PPO"
    records = [dict(record("imitator", "uavbench/paper-v0", k, 0, 7000.0 + k), training_note=note) for k in range(2)]
    records += [record("random", "uavbench/paper-v0", k, 0, 16000.0) for k in range(2)]
    render_leaderboard(records, tmp_path, plots=False, html=False)
    md = (tmp_path / "paper" / "LEADERBOARD.md").read_text()
    assert [r[1] for r in table_rows(md)] == ["imitator †", "random"]
    assert f"- † imitator: {note}" in md


def test_the_harness_records_the_agents_training_note(tmp_path):
    from uavbench.bench.execution.run import run_protocol

    records = run_protocol(["cellpick", "random"], ["uavbench/paper-v0"], tier="smoke",
                           store=tmp_path / "r.sqlite", progress=False)
    notes = {r.agent: r.training_note for r in records}
    assert notes["cellpick"].startswith("imitation start") and notes["random"] == ""


TOY_FAMILY = """
family = "toyaxis"
version = 0
description = "A family added by a test: two horizons."

[defaults]
n_sensors = 10
cells_per_side = 4
cell_side_m = 50.0
n_uavs = 1
placement = "uniform"
stream = "toyaxis"
disaster = { model = "landslide", fraction_moved = 0.3, displacement_m = 50.0 }
train_seeds = { start = 0, count = 3 }
test_seeds = { start = 100, count = 2 }

[[variants]]
name = "short"
params = { horizon_s = 600.0 }

[[variants]]
name = "long"
params = { horizon_s = 1200.0 }
"""


def test_a_family_added_later_gets_its_axis_plot_and_section(tmp_path, monkeypatch):
    """No code knows the toy family: its axis (the horizon), plot and leaderboard section come from its file."""
    from uavbench.bench.report.plots import plot_along_axis
    from uavbench.tasks import register_family_file
    from uavbench.tasks.axis import family_axis
    from uavbench.tasks.registry import default_registry

    registry = default_registry()  # registered for this test only: the other tests of this worker see the catalogue
    monkeypatch.setattr(registry, "_specs", dict(registry._specs))
    monkeypatch.setattr(registry, "_families", dict(registry._families))

    path = tmp_path / "toyaxis.toml"
    path.write_text(TOY_FAMILY)
    register_family_file(path)
    axis = family_axis("toyaxis")
    assert axis.field == "params.horizon_s" and not axis.ordinal
    assert axis.values == {"uavbench/toyaxis-short-v0": 600.0, "uavbench/toyaxis-long-v0": 1200.0}
    records = [record(agent, f"uavbench/toyaxis-{v}-v0", k, 0, j * (2 if v == "long" else 1), privileged=priv)
               for v in ("short", "long") for agent, (priv, js) in AGENTS.items() for k, j in enumerate(js[:2])]
    out = tmp_path / "lb"
    render_leaderboard(records, out)
    assert (out / "toyaxis" / "along_smoke.png").read_bytes()[:8] == PNG_MAGIC
    md = (out / "toyaxis" / "LEADERBOARD.md").read_text()
    assert "`uavbench/toyaxis-long-v0`" in md and "along_smoke.png" in md
    index = (out / "README.md").read_text()
    toy_line = next(line for line in index.splitlines() if "toyaxis" in line)
    # the finding, from the numbers: the tour's J doubles from the short horizon to the long one
    tour_short = sum(AGENTS["tour"][1][:2]) / 2
    assert f"tour {tour_short:,.0f} → {2 * tour_short:,.0f} (+100 %)" in toy_line
    assert "horizon s 600 to 1200" in toy_line
    assert "+100 %" in (out / "index.html").read_text()
    board = build_boards(records)["toyaxis"][0]
    with pytest.raises(ValueError, match="no axis"):
        plot_along_axis(build_boards(paper_records())["paper"][0], tmp_path / "x.png")
    assert plot_along_axis(board, tmp_path / "y.png").exists()


def test_plots_find_the_records_of_rows_with_a_training_note():
    """A row's label carries † for an agent with a training note; its records must still be plotted."""
    from uavbench.bench.report.plots import _group_records, _row_key

    records = [dict(r, training_note="imitation start") if r["agent"] == "learner" else r for r in paper_records()]
    board = build_boards(records)["paper"][0]
    learner = next(row for row in board.rows if row.agent == "learner")
    assert learner.label.endswith("†")
    assert len(_group_records(board)[_row_key(learner)]) == 4  # its ok runs (one failed)


# Forged submissions ------------------------------------------------------------------------------
def _ranked(out: Path) -> list[str]:
    return [r[1] for r in table_rows((out / "paper" / "LEADERBOARD.md").read_text())]


@pytest.mark.parametrize("anchor", ["signature", "ledger"])
def test_a_score_edited_with_its_hash_recomputed_is_not_ranked(anchor, tmp_path):
    """The forger edits J in metadata.json and recomputes results_sha256: neither the maintainer's
    signature nor the harness's ledger vouches for it any more, so it is listed as not ranked."""
    out = tmp_path / "lb"
    meta = write_submission(out, "forged", [5500.0] * 4, key=TEST_KEY if anchor == "signature" else None)
    ledger = None
    if anchor == "ledger":
        ledger = tmp_path / "submissions.sqlite"
        with Ledger(ledger) as book:
            book.record("forged", meta["results"], "submit")
    kwargs = {"key": TEST_KEY} if anchor == "signature" else {"ledger": ledger}
    render_leaderboard(paper_records(), out, plots=False, html=False, **kwargs)
    assert "forged (submission) ‡" in _ranked(out)  # vouched for as filed
    for rec in meta["results"]:
        rec["metrics"]["J"] = 1.0
    meta["results_sha256"] = results_sha256(meta["results"])
    (out / "submissions" / "forged" / "metadata.json").write_text(json.dumps(meta))
    render_leaderboard(paper_records(), out, plots=False, html=False, **kwargs)
    assert not any(label.startswith("forged") for label in _ranked(out))
    index = (out / "README.md").read_text()
    assert "## Submissions not ranked" in index and "- `forged`:" in index
    why = "the signature does not match" if anchor == "signature" else "its results differ from the ledger's"
    assert why in index


def test_the_ledger_not_metadata_json_gives_the_scores(tmp_path):
    """A submission in the ledger is ranked from the ledger's records: metadata.json is not read for scores."""
    out = tmp_path / "lb"
    meta = write_submission(out, "honest", [5500.0] * 4, key=None)
    with Ledger(tmp_path / "submissions.sqlite") as book:
        book.record("honest", meta["results"], "submit")
    render_leaderboard(paper_records(), out, plots=False, html=False, ledger=tmp_path / "submissions.sqlite")
    row = next(r for r in table_rows((out / "paper" / "LEADERBOARD.md").read_text()) if r[1].startswith("honest"))
    assert row[3].startswith("5500.0")


def test_an_unsigned_submission_without_a_ledger_is_not_ranked(tmp_path):
    out = tmp_path / "lb"
    write_submission(out, "nobody-knows", [5500.0] * 4, key=None)
    render_leaderboard(paper_records(), out, plots=False, html=False)
    assert not any(label.startswith("nobody-knows") for label in _ranked(out))
    assert "nothing vouches for its results" in (out / "README.md").read_text()


def test_a_submission_without_a_whole_sandbox_memory_cap_says_so(tmp_path):
    out = tmp_path / "lb"
    write_submission(out, "uncapped", [5500.0] * 4,
                     memory="not capped: 4096 MiB per process only (RLIMIT_AS); no cgroup: Permission denied")
    render_leaderboard(paper_records(), out, plots=False, html=False, key=TEST_KEY)
    md = (out / "paper" / "LEADERBOARD.md").read_text()
    assert ("- ‡ uncapped (submission): sandbox bwrap; training budget self-reported (counted in the agent's own "
            "process, which the agent controls); whole-sandbox memory not capped, RLIMIT_AS per process only "
            "(no cgroup: Permission denied)") in md


def test_wall_time_over_the_tiers_allowance_is_marked_a_violation(tmp_path):
    out = tmp_path / "lb"
    write_submission(out, "slow", [5500.0] * 4, wall_s=301.0)  # smoke allows 300 s a run
    render_leaderboard(paper_records(), out, plots=False, key=TEST_KEY)
    md = (out / "paper" / "LEADERBOARD.md").read_text()
    assert ("- ‡ slow (submission): sandbox bwrap; training budget self-reported (counted in the agent's own "
            "process, which the agent controls); **violation**: 4 runs over the tier's wall-time allowance of "
            "300 s (longest 301 s)") in md
    assert 'title="sandbox bwrap' in (out / "paper" / "index.html").read_text()


def test_not_applicable_pairs_are_listed_not_scored(tmp_path):
    k1, k2 = "uavbench/fleet-k1-v0", "uavbench/fleet-k2-v0"
    why = "solo is a single-UAV agent; uavbench/fleet-k2-v0 has K = 2 UAVs"
    records = [record("solo", k1, k, 0, 7000.0 + k) for k in range(2)]
    records += [record("solo", k2, k, 0, None, status="not_applicable", reason=why) for k in range(2)]
    records += [record("random", t, k, 0, 16000.0) for t in (k1, k2) for k in range(2)]
    boards = build_boards(records)
    (board,) = boards["fleet"]
    assert board.not_applicable == [("solo", k2, why)]
    assert {row.agent: (row.runs, row.failures) for row in board.rows} == {"solo": (2, 0), "random": (4, 0)}
    assert [row.agent for row in board.variants[k2]] == ["random"]
    render_leaderboard(records, tmp_path, plots=False, html=True)
    md = (tmp_path / "fleet" / "LEADERBOARD.md").read_text()
    assert f"- solo on `{k2}`: {why}" in md and "Failed runs" not in md
    assert f"- solo: scored on 1 of the 2 variants (`{k1}`)" in md  # its mean J is not the family's
    assert "- random: scored on" not in md
    assert "not applicable (not run)" in (tmp_path / "fleet" / "index.html").read_text()


def test_a_rendered_folder_read_back_as_a_store_keeps_its_not_applicable_pairs(tmp_path):
    k1, k2 = "uavbench/fleet-k1-v0", "uavbench/fleet-k2-v0"
    why = "solo is a single-UAV agent; uavbench/fleet-k2-v0 has K = 2 UAVs"
    records = [record("solo", k1, 0, 0, 7000.0), record("random", k1, 0, 0, 16000.0),
               record("random", k2, 0, 0, 15000.0),
               record("solo", k2, 0, 0, None, status="not_applicable", reason=why)]
    first, second = tmp_path / "first", tmp_path / "second"
    render_leaderboard(records, first, plots=False, html=False)
    for store, out in ((first, second), (first / "fleet", tmp_path / "third")):  # the folders are the store
        render_leaderboard(store, out, plots=False, html=False)
        md = (out / "fleet" / "LEADERBOARD.md").read_text()
        assert f"- solo on `{k2}`: {why}" in md and "| random |" in md and "| solo |" in md
