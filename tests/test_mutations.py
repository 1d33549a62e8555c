"""Issue 17: the mutation test of the conformance suite (famc.conformance.mutations).

The full run (every mutation against every stream) is a command,
``python -m famc.conformance --mutations``, not a test: it takes minutes.  Here:
every mutation's snippet still occurs exactly once in the sources (cheap, no
decoding), and a small fixed sample runs end to end — three alternative
readings that each must be killed by the stream built for it, and one edit that
changes nothing, which must survive (a harness that kills everything proves
nothing).
"""
from __future__ import annotations

from pathlib import Path

import pytest

from famc.conformance import mutations as mu
from famc.conformance.runner import main as runner_main, package_streams


def test_the_list_is_long_and_documented():
    assert len(mu.MUTATIONS) >= 40
    names = [m.name for m in mu.MUTATIONS]
    assert len(set(names)) == len(names)
    for m in mu.MUTATIONS:
        assert m.clause and len(m.reading) > 20, m.name
        assert m.file.split("/")[0] in mu.PACKAGES, m.name
    # The five readings issue 17 names are in the list.
    for name in ("walk_cap_17", "candidates_cap_9", "cache_size_255", "incident_lower_corner_first",
                 "tree_tie_largest", "tree_edges_once", "krem_floor"):
        assert name in names


def test_every_snippet_matches_the_sources_exactly_once():
    """A refactor that moves a snippet must update the mutation, not silently test nothing."""
    assert mu.snippet_problems() == []


def test_apply_refuses_a_snippet_that_does_not_occur_once(tmp_path):
    root = mu.copy_sources(tmp_path)
    assert (root / "famc" / "bitstream" / "dct.py").is_file()
    assert not (root / "famc" / "conformance" / "streams").exists()
    twice = mu.Mutation("twice", "5.1", "a snippet found twice", "bitstream/dct.py", "import", "import")
    with pytest.raises(ValueError, match="occurs"):
        mu.apply(twice, root)
    assert mu.snippet_problems([twice]) == ["twice: replacement equals the snippet",
                                           f"twice: snippet occurs "
                                           f"{(mu.source_dirs()['bitstream'] / 'dct.py').read_text().count('import')}"
                                           " times in bitstream/dct.py, not 1"]


#: Each sample mutation and the corner stream built to detect it.
SAMPLE = {"walk_cap_17": "famc_c17_mesh_corners", "tree_tie_largest": "famc_c18_part_corners",
          "krem_floor": "famc_c19_residual_corners"}
#: A change of a comment: the decoder is the same, so the suite must not "detect" it.
HARMLESS = mu.Mutation("comment_only", "8.5", "a comment reworded", "bitstream/dct.py",
                       "#: Fractional bits of the integer basis table (8.5).",
                       "#: The basis table's fractional bits (8.5).")


def test_a_sample_of_mutations_runs_end_to_end():
    chosen = [m for m in mu.MUTATIONS if m.name in SAMPLE] + [HARMLESS]
    results = mu.run_mutations(chosen, names=sorted(SAMPLE.values()), jobs=2)
    by_name = {r.mutation.name: r for r in results}
    for name, stream in SAMPLE.items():
        r = by_name[name]
        assert r.killed and r.stream == stream, (name, r.stream, r.detail)
        assert name in mu.format_result(r) and "KILLED" in mu.format_result(r)
    assert not by_name["comment_only"].killed, by_name["comment_only"].detail
    assert mu.summary(results) == "mutation kill rate: 3 of 4 (75.0 %)"


def test_runner_lists_the_mutations(capsys):
    assert runner_main(["--list-mutations"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(mu.MUTATIONS) and out[0].startswith(mu.MUTATIONS[0].name)


def test_the_package_streams_are_where_the_harness_looks():
    assert Path(package_streams(), "md5.txt").is_file()
