"""docs/paper-claims.md: the verdict rule, and the page as the boards give it today."""

from pathlib import Path

from smm_gym.cli import main
from smm_gym.evaluation.paper_claims import CLAIMS, FAILS, HOLDS, QUALIFIED, Claim, judge

ROOT = Path(__file__).resolve().parent.parent
CLAIM = Claim("x", "b", "e", ("s1", "s2"), "f.png", beside=("other",))


def board(cells):
    keys = ("episodes", "success", "success_1cm", "success_inria")
    return {("e", s, c): dict(zip(keys, v, strict=True)) for (s, c), v in cells.items()}


def test_the_verdict_needs_every_cell():
    good, loose, bad = (10, 0.5, 0.9, 1.0), (10, 0.2, 0.4, 0.5), (10, 0.0, 0.1, 0.4)
    assert judge(CLAIM, board({("s1", "smm"): good, ("s2", "smm"): good}))[0] == HOLDS
    assert judge(CLAIM, board({("s1", "smm"): good, ("s2", "smm"): loose}))[0] == QUALIFIED
    assert judge(CLAIM, board({("s1", "smm"): good, ("s2", "smm"): bad}))[0] == FAILS
    assert judge(CLAIM, board({("s1", "smm"): good}))[0].startswith("not measured")
    both = board({("s1", "smm"): good, ("s2", "smm"): bad, ("s1", "other"): good})
    rates = judge(CLAIM, both)[1]
    assert rates["smm"]["success_1cm"] == 0.5 and "other" not in rates  # pooled over both cells


def test_every_claim_names_a_board_cell_and_figure_that_exist():
    for claim in CLAIMS:
        assert (ROOT / "results" / claim.figure).is_file(), claim.figure
        text = (ROOT / "results" / claim.board / "leaderboard.csv").read_text()
        for scenario in claim.scenarios:
            assert f"{claim.env},{scenario}," in text, (claim.board, scenario)


def test_the_docs_page_is_what_the_boards_give(tmp_path):
    out = tmp_path / "docs" / "paper-claims.md"
    out.parent.mkdir()
    (tmp_path / "results").symlink_to(ROOT / "results")
    assert main(["claims", "--results", str(tmp_path / "results"), "--out", str(out)]) == 0
    assert out.read_text() == (ROOT / "docs" / "paper-claims.md").read_text()
