"""Docs that cannot go stale (issue 12): every `contin` command shown in README.md and docs/*.md
is run, and every number of its shown output, and every tagged number of the prose, is compared
with a real run. The machinery is in tests/docs_blocks.py.

Running
=======

Command blocks are fenced blocks of type ``console``, ``bash``, ``sh`` or ``shell`` holding at
least one `contin` command (a line starting with ``contin``, after optional ``NAME=value``
assignments); other fenced blocks (python, plain synopses) are not run. The blocks of a page run
in page order in one temporary folder per page, each command through ``bash -c`` with:

* the `contin` console script of this interpreter first on PATH (``python -m contin`` does not
  exist; ``python -m contin.cli`` is the fallback when no script is installed);
* ``CONTIN_CACHE_DIR``: one shared compilation cache ($CONTIN_CACHE_DIR, else the CLI's default
  ~/.cache/contin/jax);
* ``CONTIN_PROGRESS_EVERY`` so large that the plain progress lines of long runs (timing-dependent;
  a terminal shows a bar that vanishes instead) stay out of the output.

A command that names no file of its page's folder (other than its ``-o``) runs once per session:
where it appears again, on any page, its output and the files it wrote are reused.

The block format
================

* ``console`` block: a line ``$ COMMAND`` is a command (a trailing ``\\`` continues it on the next
  line); the lines up to the next ``$`` are its shown output, stdout and stderr as they come. A
  last line ``[exit N]`` is the expected exit status (default 0). No lines: the output is not
  shown and not compared (the exit status still is).
* ``bash`` block: each line (``\\`` continues) is a command with no shown output; it must exit 0,
  or the block's ``exit=N``. A ``#`` comment after a command is not compared unless a number in it
  is tagged (``docs-number`` with ``text=``, below). Lines that are not `contin` commands (pip,
  python) are not run.

Shown text is compared line by line with the real output:

* the text must match, numbers aside: runs of spaces, and of the rules ``━ ─ ═`` of rich tables,
  match any length (columns may widen). Every number (``-1.2e+06``, ``340.5``; not the digits of
  words such as ``H1``, ``y_w1``, ``eq.h5``) is compared within ``rtol``/``atol`` (default 1e-6
  and 1e-12): |real - shown| <= atol + rtol max(|shown|, |real|). A line must have as many
  numbers as the real one; when the text or the count differs the failure shows a diff.
* a line ``...`` alone stands for any number of lines (none included); without one at the start
  (end), the shown output starts (ends) where the real one does.
* a line ending in ``...`` is cut: it matches a real line that starts like it.
* ``…`` (U+2026) matches any text within a line, whose numbers are not compared: for what
  legitimately varies (timings, paths, PIDs, dates, hashes).

Shown output that starts with ``{`` or ``[`` and parses as JSON with elisions is compared
structurally with the JSON the command prints on stdout, whatever the layout: ``...`` (or ``…``)
as a member of an object leaves out the other members (without one the keys must be the same); as
an item of a list it stands for any number of items there (``[...]``: any list; ``[a, ...]``:
starts with a; ``[..., a, ...]``: contains a); as a value (``"units": ...``), any value. Numbers
within the tolerances, strings as a line of text above, true/false/null exactly.

Markup (HTML comments, invisible on the rendered page)
======================================================

* ``<!-- docs-test: page rtol=1e-6 atol=1e-12 slow -->`` anywhere: the page's tolerances, and
  with ``slow`` every block of the page is slow unless it says ``fast`` (or ``long``).
* ``<!-- docs-test: KEY=VALUE ... -->`` before a fenced block applies to it: ``rtol=``,
  ``atol=``; ``ignore=key1,key2`` (JSON keys whose values are not compared); ``exit=N`` (bash
  blocks); ``slow`` (run by ``-m slow``, as CI does after the default run); ``long="why"`` (more
  than CI affords: ``-m long``); ``fast``; ``skip="why"``; ``timeout=SECONDS`` (per command,
  default 900); ``setup="shell command"`` (run first in the page's folder, its output unchecked).
* ``<!-- docs-file: NAME -->`` before a fenced block (a python problem file): the block is written
  to NAME in the page's folder; ``<!-- docs-file: NAME`` + lines + ``-->``: a file the page does
  not show.
* ``<!-- docs-number: cmd="contin ... --json" field="special_points[label=H1].params.v" -->``
  directly before a number of the prose: the number must be that JSON field of the command's
  output rounded to the digits shown (with ``rtol=``/``atol=``: within those instead; ``scale=1e3``
  multiplies the field first, m to mm; ``abs`` takes its absolute value). ``field`` is a path of
  keys, ``[index]`` (``[-1]``: the last) and ``[key=value]`` (the first item whose key is value).
  With ``text="r = 1"`` the tag goes before a fenced block and checks the number in that text in
  a ``#`` comment of the block. ``<!-- docs-cmd: name=eq cmd="contin ..." [slow|long="why"] -->``
  anywhere on the page names a command for ``cmd=eq``. These commands run in the page's folder
  after the blocks whose files they read; their JSON is that of the last command of the line.

Items: one per command block (``PAGE:LINE command``) and one per prose command
(``PAGE numbers: NAME``), marked ``slow`` or ``long`` as tagged. A block (or prose command) run
without the earlier blocks of its page first runs, unchecked, those that write the files it
reads (``-o FILE``, ``-o PREFIX`` for ``PREFIX_*``; read: ``FILE.h5`` and ``FILE.h5:LABEL``
arguments).

Update mode (never run by the test)
===================================

    python tests/test_docs.py --update [PAGE ...] [--long] [--prose]

reruns the pages' blocks (all pages by default; ``long`` blocks only with ``--long``) and
rewrites the shown output of each command whose run disagrees with it: where the text still
matches, only the lines whose numbers disagree (elisions and cut lines kept); where it does not,
the whole real output (trim it by hand); JSON keeps its layout and elisions unless its keys
changed. A command whose exit status differs from the page's is not rewritten. ``--prose`` also
rewrites tagged prose numbers, to the digits shown. Review the result with ``git diff``.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import docs_blocks as db  # noqa: E402

try:
    import pytest
except ImportError:  # update mode needs no pytest
    pytest = None


def _items():
    """(id, marks, page, kind, what) for every block and prose command of every page."""
    out = []
    for page in db.load_pages():
        for k, blk in enumerate(page.blocks):
            out.append((blk.name, blk.marker, blk.opts, page.path, "block", k))
        for cmd, nums in db.number_commands(page).items():
            opts = nums[0].opts
            marker = "long" if "long" in opts else "slow" if "slow" in opts else None
            label = opts.get("name") or " ".join(cmd.split()[1:3])
            out.append((f"{page.path} numbers: {label}", marker, opts, page.path, "numbers", cmd))
    return out


if pytest is not None:
    _PARAMS = []
    for ident, marker, opts, path, kind, what in _items():
        marks = [getattr(pytest.mark, marker)] if marker else []
        if "skip" in opts:
            marks.append(pytest.mark.skip(reason=opts["skip"]))
        _PARAMS.append(pytest.param(path, kind, what, id=ident, marks=marks))

    @pytest.fixture(scope="module")
    def docs_session(tmp_path_factory):
        """The pages' runs, sharing one session (console script, cache, file-free runs)."""
        return {"session": db.Session(tmp_path_factory.mktemp("docs")), "runs": {}}

    def _run(state, path) -> db.PageRun:
        if path not in state["runs"]:
            state["runs"][path] = db.PageRun(db.parse_page(path), state["session"])
        return state["runs"][path]

    @pytest.mark.parametrize("path, kind, what", _PARAMS)
    def test_doc(docs_session, path, kind, what):
        """A command block runs as its page shows it; tagged prose numbers are the real ones."""
        run = _run(docs_session, path)
        if kind == "block":
            problems, results = run.check_block(what)
            for c, r in results:
                print(f"{r.seconds:7.1f} s{' (cached)' if r.cached else ''}  $ {c.cmd}")
        else:
            problems, r = run.check_numbers(what)
            print(f"{r.seconds:7.1f} s{' (cached)' if r.cached else ''}  $ {what}")
        assert not problems, "\n\n".join(problems)

    # -- the comparator itself ----------------------------------------------------------------

    ROW = ("│ H1    │ 340.5454764 │ [0, 0, 0, 0] │ omega=122.823, frequency_hz=19.548, "
           "l1=0.226597, hopf_type=subcritical │")

    def test_numbers_of_a_table_row():
        """Numbers are found in a rich table row; digits of labels and file names are not."""
        assert db.numbers(ROW) == [340.5454764, 0, 0, 0, 0, 122.823, 19.548, 0.226597]
        assert db.numbers("files: study_hopf_curve_1.h5 EP2 y_w1 kx=1e+06 v=\u22120.5") == \
            [1e6, -0.5]

    def test_a_wrong_number_fails():
        """One digit off in one number is reported with the shown and the real value."""
        real = [ROW]
        assert db.compare_text([ROW], real, 1e-6, 1e-12) == []
        wrong = ROW.replace("0.226597", "0.226697")
        problems = db.compare_text([wrong], real, 1e-6, 1e-12)
        assert len(problems) == 1 and "shown 0.226697, real 0.226597" in problems[0]
        assert db.compare_text([wrong], real, 1e-3, 0) == []

    def test_text_and_counts_must_match():
        """Another word, a missing number or a missing line fails with a diff."""
        assert db.compare_text([ROW.replace("subcritical", "supercritical")], [ROW], 1, 1)
        assert db.compare_text([ROW.replace("[0, 0, 0, 0]", "[0, 0, 0]")], [ROW], 1, 1)
        assert db.compare_text([ROW], [ROW, "branch written to eq.h5"], 1, 1)
        narrower = " ".join(ROW.split())               # rich's columns: any width
        assert db.compare_text([narrower], [ROW], 1e-6, 0) == []

    def test_elisions_and_cut_lines():
        """`...` leaves out lines, a line ending in `...` is cut, `…` matches anything."""
        real = ["title", "┏━━━┓", ROW, "└───┘", "branch written to eq.h5"]
        assert db.compare_text(["...", ROW, "..."], real, 1e-6, 0) == []
        assert db.compare_text(["...", ROW[:60] + " ...", "...", "branch written to eq.h5"],
                               real, 1e-6, 0) == []
        assert db.compare_text(["title", "...", "branch written to …"], real, 0, 0) == []
        assert db.compare_text(["...", "branch written to eq.h5", "..."], real, 0, 0) == []
        assert db.compare_text([ROW, "..."], real, 1e-6, 0)        # not the first line
        assert db.compare_text(["took 12.5 s"], ["took 3.1 s"], 1e-6, 0)
        assert db.compare_text(["took … s"], ["took 3.1 s"], 1e-6, 0) == []

    def test_json_with_elisions():
        """Shown JSON is compared by structure; `...` leaves out members and items."""
        real = {"kind": "equilibria", "n_points": 32, "special_points": [
            {"label": "EP1", "params": {"v": 20.0, "m": 1400.0}},
            {"label": "H1", "params": {"v": 340.5454763763478, "m": 1400.0}},
            {"label": "EP2", "params": {"v": 400.0, "m": 1400.0}}]}
        shown = db.parse_elided_json(
            '{"kind": "equilibria", "n_points": 32, "special_points": [\n'
            ' {"label": "EP1", ...},\n {"label": "H1", "params": {"v": 340.5454763763472, ...}},'
            '\n ...]}')
        assert db.compare_json(shown, real, 1e-9, 0) == []
        bad = db.parse_elided_json('{"kind": "equilibria", "n_points": 33, '
                                   '"special_points": [...]}')
        assert db.compare_json(bad, real, 1e-9, 0) == ["n_points: shown 33, real 32 "
                                                       "(rtol=1e-09, atol=0)"]
        wrong = db.parse_elided_json('{"special_points": [..., {"label": "H1", "params": '
                                     '{"v": 340.6, ...}}, ...], ...}')
        assert db.compare_json(wrong, real, 1e-6, 0) == [
            "special_points[1].params.v: shown 340.6, real 340.5454763763478 (rtol=1e-06, atol=0)"]
        assert db.compare_json(db.parse_elided_json('{"kind": "equilibria"}'), real, 0, 0)
        assert db.compare_json(db.parse_elided_json('{"special_points": [{"label": "H1", ...},'
                                                    ' ...], ...}'), real, 0, 0)

    def test_json_update_keeps_the_layout():
        """Update mode puts the real value in place of a stale one and keeps the rest."""
        text = '{"v": 340.5,\n "n": 32, "x": [...], ...}'
        shown = db.parse_elided_json(text)
        real = {"v": 340.55, "n": 32, "x": [1, 2], "m": 3}
        new = db.merge_json(shown, real, 1e-6, 0)
        assert db.updated_json(text, shown, new) == '{"v": 340.55,\n "n": 32, "x": [...], ...}'

    def test_text_update_keeps_elisions():
        """Update mode rewrites only the shown lines that disagree, keeping `...`."""
        real = ["title", ROW.replace("0.226597", "0.3"), "branch written to eq.h5"]
        assert db.updated_text(["...", ROW, "..."], real, 1e-6, 0) == ["...", real[1], "..."]

    PAGE = """<!-- docs-test: page rtol=1e-3 -->
<!-- docs-cmd: name=eq cmd="contin eq lorenz --param r --stop 30 --json" slow -->
Lorenz at r = <!-- docs-number: cmd=eq field="special_points[label=BP1].params.r" -->1.

```console
$ contin eq lorenz --param r --stop 30 \\
    -o o.h5 -q
...
$ contin eq nosuch -p v --stop 1
contin: unknown problem 'nosuch'…
[exit 2]
```

<!-- docs-test: long="an hour" -->
```bash
contin plot o.h5 -o o.png   # the figure
pip install .
```
"""

    def test_a_page_is_parsed_into_blocks_numbers_and_needs(tmp_path):
        """Console and bash blocks, continuation lines, exit statuses, markers, tagged numbers
        and the blocks a block needs (by the files it reads) come out of a page."""
        page = db.parse_page("x.md", PAGE)
        assert page.opts == {"rtol": "1e-3"}
        first, second = page.blocks
        assert [c.cmd for c in first.commands] == ["contin eq lorenz --param r --stop 30 -o o.h5 -q",
                                                  "contin eq nosuch -p v --stop 1"]
        assert [c.exit for c in first.commands] == [0, 2] and first.marker is None
        assert second.marker == "long" and second.not_run == ["pip install ."]
        assert first.tol(page.opts) == (1e-3, db.DEFAULT_ATOL)
        (n,) = page.numbers
        assert n.text == "1" and n.cmd.startswith("contin eq lorenz") and "slow" in n.opts
        run = db.PageRun(page, db.Session(tmp_path))
        assert run.needs(1) == [0] and run.needs(0) == []
        assert db.Session.pure("contin eq lorenz --param r --stop 30 -o o.h5", tmp_path)
        (run.folder / "o.h5").write_text("")
        assert not db.Session.pure("contin plot o.h5 -o o.png", run.folder)

    def test_prose_numbers_are_rounded_values():
        """A prose number must be the real value rounded to its digits."""
        assert db.rounded_close("340.5", 340.5454)
        assert not db.rounded_close("340.6", 340.5454)
        assert db.rounded_close("1.129e7", 11292388.3)
        assert not db.rounded_close("1.12e7", 11292388.3)
        assert db.rounded_close("\u22120.136", -0.13633)
        assert db.format_like("1.129e7", 11302388.3) == "1.130e7"
        assert db.format_like("219.7", 219.66) == "219.7"

    def test_every_block_and_tag_is_collected():
        """The pages parse; every page's contin blocks are items; tags name commands and
        fields; slow/long/skip blocks say why where the format asks for it."""
        pages = db.load_pages()
        assert sum(len(p.blocks) for p in pages) >= 40
        for p in pages:
            for b in p.blocks:
                assert "long" not in b.opts or b.opts["long"], f"{b.name}: long needs a reason"
                assert "skip" not in b.opts or b.opts["skip"], f"{b.name}: skip needs a reason"
        tagged = {p.path: len(p.numbers) for p in pages}
        for path in ("README.md", "docs/getting-started.md", "docs/tutorial-hopf-to-cycles.md",
                     "docs/tutorial-hopf-type-across-kx.md", "docs/bogie-hunting.md"):
            assert tagged[path] >= 3, f"{path}: its key numbers are not tagged"


def main(argv=None) -> int:
    """``--update [PAGE ...] [--long] [--prose]``: rewrite the shown output from real runs."""
    import argparse

    ap = argparse.ArgumentParser(prog="python tests/test_docs.py", description=main.__doc__)
    ap.add_argument("--update", action="store_true", required=True)
    ap.add_argument("--long", action="store_true", help="also run the blocks marked long")
    ap.add_argument("--prose", action="store_true", help="also rewrite tagged prose numbers")
    ap.add_argument("pages", nargs="*", help="README.md, docs/NAME.md (default: all)")
    args = ap.parse_args(argv)
    pages = [str(Path(p).resolve().relative_to(db.ROOT)) if Path(p).exists() else p
             for p in args.pages] or db.PAGES
    changed = db.update_pages(pages, include_long=args.long, prose=args.prose)
    print("rewritten: " + (", ".join(changed) or "nothing") + " (review with git diff)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
