"""The results page: built from records alone, every link resolves, and in a real headless
browser it loads without console errors and sorts its tables."""

import json
import os
import re
import shutil

import pytest

from smm_gym.cli import main
from smm_gym.evaluation.runner import evaluate

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A results directory: two controllers on one cell, a malformed line, a tuning study."""
    directory = tmp_path_factory.mktemp("results")
    store = directory / "results.jsonl"
    for controller in ("pbvs", "photometric"):
        evaluate(
            controller,
            "Planar3DoF-v0",
            "paper-table1",
            episodes=3,
            max_steps=60,
            output=store,
            env_kwargs={"image_size": (32, 32)},
        )
    with store.open("a") as handle:
        handle.write("{not json\n")
        handle.write(json.dumps({"env": "e"}) + "\n")
    optuna = pytest.importorskip("optuna")
    (directory / "tuning").mkdir()
    study = optuna.create_study(
        study_name="toy", storage=f"sqlite:///{directory / 'tuning' / 'toy.db'}"
    )
    study.optimize(lambda t: (t.suggest_float("gain", 1, 10) - 4) ** 2, n_trials=6)
    return directory


@pytest.fixture(scope="module")
def page(results):
    assert main(["report", str(results)]) == 0
    return results / "report" / "index.html"


def test_bad_lines_are_reported_one_line_each_and_the_page_is_still_written(results, capsys):
    assert main(["report", str(results), "--out", str(results / "again")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("smm-gym report: ") for line in err)
    assert "results.jsonl:7" in err[0] and "results.jsonl:8" in err[1]
    text = (results / "again" / "index.html").read_text()
    assert "6 episodes of 2 controllers on 1 cells" in text


def test_an_empty_directory_still_gets_a_page(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 0
    assert "no record store" in capsys.readouterr().err
    assert "No records" in (tmp_path / "report" / "index.html").read_text()


def test_every_linked_file_exists_and_each_cell_shows_every_controller(page):
    text = page.read_text()
    links = re.findall(r"(?:src|href)='([^']+)'", text)
    assert links and all((page.parent / link).is_file() for link in links)
    for controller in ("pbvs", "photometric"):
        assert f"{controller}-smm_gym_Planar3DoF-v0-paper-table1-0-" in text  # GIF and curves
    gifs = [link for link in links if link.endswith(".gif")]
    assert len(gifs) == 2 and all((page.parent / g).read_bytes()[:6] == b"GIF89a" for g in gifs)
    assert "plot_optimization_history" in text or "Optimization History" in text


@pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium executable (Debian: apt install chromium)"
)
def test_the_page_in_a_real_browser(page):
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        tab = browser.new_page()
        errors = []
        tab.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        tab.on("pageerror", lambda e: errors.append(str(e)))
        tab.goto(page.as_uri())
        tab.wait_for_load_state("load")
        assert errors == []
        table = tab.locator("#t-headline")
        names = lambda: table.locator("tbody tr td:first-child").all_inner_texts()  # noqa: E731
        times = lambda: [  # noqa: E731
            float(t) for t in table.locator("tbody tr td:nth-child(8)").all_inner_texts()
        ]
        before = names()
        table.locator("th", has_text="ms/step").click()
        assert times() == sorted(times(), reverse=True)
        first = names()
        table.locator("th", has_text="ms/step").click()
        assert times() == sorted(times()) and names() == first[::-1]
        assert sorted(before) == sorted(first) and len(set(times())) == 2
        images = tab.locator("img").evaluate_all("els => els.map(e => [e.src, e.loading])")
        assert images
        tab.locator("details summary").first.click()
        loaded = tab.locator("details[open] img").first
        loaded.wait_for()
        assert loaded.evaluate("e => e.complete && e.naturalWidth > 0")
        assert errors == []  # none after the clicks either
        browser.close()
    assert os.path.getsize(page) > 1000
