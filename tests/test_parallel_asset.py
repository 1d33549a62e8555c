"""``--jobs``: the Asset surface coded in a forked worker beside the segmentation
(pipeline.build_model, parallel.in_fork) gives the serial stream — also when the coded
triangulation differs from the input fans the segmentation started on."""
from __future__ import annotations

import os

import numpy as np
import pytest

from famc.bitstream.surface import Polygons, Surface
from famc.conformance.evaluation.variants import grow_charts, merge_quads, split_seams
from famc.encoder import parallel, pipeline
from famc.encoder.config import EncoderConfig
from famc.encoder.samples import make_sample


@pytest.fixture
def no_thresholds(monkeypatch):
    """Forks and threads even for the tiny sample (the forked workers inherit the patch)."""
    monkeypatch.setattr(parallel, "POOL_MIN_WORK", 0)
    monkeypatch.setattr(parallel, "THREAD_MIN_WORK", 0)
    monkeypatch.setattr(parallel, "MIN_BLOCK_VERTICES", 1)


@pytest.fixture(scope="module")
def seams():
    s = make_sample("articulated_chain")
    faces = np.asarray(s.faces, dtype=np.int64)
    return split_seams(s.frames[:16], faces, grow_charts(faces, 10, seed=4))


def _segmentations(monkeypatch) -> list[int]:
    """The pids of every ``pipeline._segmentation`` call from now on (this process's)."""
    calls, real = [], pipeline._segmentation

    def counted(*args, **kwargs):
        calls.append(os.getpid())
        return real(*args, **kwargs)
    monkeypatch.setattr(pipeline, "_segmentation", counted)
    return calls


def test_triangles_coded_in_a_worker_give_the_serial_stream_and_one_segmentation(
        no_thresholds, monkeypatch, seams):
    import famc.encoder.asset_mesh as asset_mesh
    where, real = [], asset_mesh.coded_surface

    def coded(*args, **kwargs):
        where.append(os.getpid())       # appended in the worker's copy: not seen here
        return real(*args, **kwargs)
    monkeypatch.setattr(asset_mesh, "coded_surface", coded)
    calls = _segmentations(monkeypatch)
    serial = pipeline.encode_animation(seams.frames, seams.faces, EncoderConfig(jobs=1))
    # coded here: the model's surface, and the output-order twin's (vertex_order_choice.renumbered)
    here = len(where)
    assert here >= 1 and set(where) == {os.getpid()} and calls == [os.getpid()]
    where.clear()
    calls.clear()
    split = pipeline.encode_animation(seams.frames, seams.faces, EncoderConfig(jobs=2))
    assert len(where) == here - 1 and len(calls) == 1   # the model's in the worker; the guess held
    assert split.data == serial.data


def test_quads_give_the_serial_stream_and_a_wrong_guess_is_segmented_again(no_thresholds, monkeypatch, seams):
    polygons = Polygons.from_lists(merge_quads(seams.faces, seed=4))
    fans = polygons.fans()[0]
    calls = _segmentations(monkeypatch)
    serial = pipeline.encode_animation(seams.frames, fans, EncoderConfig(jobs=1), surface=Surface(polygons))
    assert len(calls) == 1
    split = pipeline.encode_animation(seams.frames, fans, EncoderConfig(jobs=2), surface=Surface(polygons))
    assert split.data == serial.data
    # A guess the segmentation reads otherwise (one triangle reversed: other oriented faces,
    # as another triangulation of a quad would be) is thrown away and segmented again.
    real = pipeline._coded_asset_faces

    def wrong_guess(frames, guessed, faces, labels, K, cfg, segmented):
        guessed = np.array(guessed, copy=True)
        guessed[0] = guessed[0, ::-1]
        return real(frames, guessed, faces, labels, K, cfg, segmented)
    monkeypatch.setattr(pipeline, "_coded_asset_faces", wrong_guess)
    calls.clear()
    again = pipeline.encode_animation(seams.frames, fans, EncoderConfig(jobs=2), surface=Surface(polygons))
    assert len(calls) == 2 and again.data == serial.data
