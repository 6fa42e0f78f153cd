"""Rendering: colour classes on a hand-built state, and GIF / PNG files that really are ones."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
from PIL import Image

from svmix import render
from svmix.envs import record
from svmix.cli import main


def test_vehicle_classes_constructed_state():
    # Env 0: a ring of 6 slots, leader = next slot. Slots 1 and 4 are RL; agents control
    # slot 1 only (slot 4 is an RL vehicle beyond the agent slots). Slot 5 is absent.
    # Controlled 1 observes its leader 2 and follower 0; 3 is nobody's neighbour of a
    # controlled vehicle (its neighbours 2 and 4 are human / uncontrolled), so grey.
    # Env 1: no agents at all -> nobody is observed.
    alive = np.array([[1, 1, 1, 1, 1, 0], [1, 1, 1, 1, 1, 1]], bool)
    is_rl = np.array([[0, 1, 0, 0, 1, 0], [0, 1, 0, 0, 0, 0]], bool)
    leader = np.array([[1, 2, 3, 4, -1, -1], [1, 2, 3, 4, 5, 0]])
    follower = np.array([[-1, 0, 1, 2, 3, -1], [5, 0, 1, 2, 3, 4]])
    agent_vehicle = np.array([[1, -1], [-1, -1]])
    k = SimpleNamespace(alive=alive, is_rl=is_rl, leader=leader, follower=follower,
                        agent_vehicle=agent_vehicle)
    cls = render.vehicle_classes(k)
    H, O, R, U, A = render.HUMAN, render.OBSERVED, render.RL, render.RL_UNCONTROLLED, \
        render.ABSENT
    assert cls.tolist() == [[O, R, O, H, U, A], [H, U, H, H, H, H]]
    # The colours the classes map to: RL red, observed blue, other humans light grey.
    red, blue, grey = (render.COLORS[c][:3] for c in (R, O, H))
    assert red[0] > 0.7 and red[1] < 0.3 and red[2] < 0.3
    assert blue[2] > 0.7 and blue[0] < 0.3
    assert np.ptp(grey) < 0.05 and grey.min() > 0.7
    assert render.COLORS[A][3] == 0.0  # absent slots are not drawn


def test_vehicle_classes_rl_neighbour_stays_red():
    # Two adjacent controlled RL vehicles observe each other, but stay red, not blue.
    k = SimpleNamespace(alive=np.ones((1, 3), bool), is_rl=np.array([[1, 1, 0]], bool),
                        leader=np.array([[1, 2, 0]]), follower=np.array([[2, 0, 1]]),
                        agent_vehicle=np.array([[0, 1]]))
    assert render.vehicle_classes(k).tolist() == [[render.RL, render.RL, render.OBSERVED]]


def test_vehicle_classes_real_kernel():
    import svmix
    env = svmix.make_vec_env("figureeight1", num_envs=2, seed=0)
    env.reset(0)
    cls = render.vehicle_classes(env.kernel)
    # figureeight1 alternates human, RL: 7 red, and every human neighbours an RL vehicle.
    assert (cls == render.RL).sum(axis=1).tolist() == [7, 7]
    assert (cls == render.OBSERVED).sum(axis=1).tolist() == [7, 7]


def test_render_gif(tmp_path, capsys):
    out = tmp_path / "ep.gif"
    rc = main(["render", "--scenario", "merge1", "--out", str(out), "--steps", "30",
               "--every", "5", "--json"])
    assert rc == 0
    r = json.loads(capsys.readouterr().out)
    assert r["frames"] == 7  # t = 0, 5, ..., 30
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == 7
        assert im.is_animated
        # Frames differ: traffic moved.
        im.seek(0)
        a = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        b = np.asarray(im.convert("RGB"))
    assert a.shape == b.shape and (a != b).any()


def test_render_png_figure_eight_shows_colours(tmp_path, capsys):
    out = tmp_path / "still.png"
    rc = main(["render", "--scenario", "figureeight1", "--out", str(out), "--steps", "20"])
    assert rc == 0
    assert "wrote" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.format == "PNG"
        px = np.asarray(im.convert("RGB")).astype(int)
    red = (px[..., 0] > 180) & (px[..., 1] < 60) & (px[..., 2] < 60)
    blue = (px[..., 2] > 180) & (px[..., 0] < 60)
    assert red.sum() > 100 and blue.sum() > 100  # RL vehicles and observed humans drawn


def test_render_policies(tmp_path):
    for pol in ("zero", "random"):
        r = record.render_episode("figureeight1", tmp_path / f"{pol}.png", steps=5,
                                  policy=pol)
        assert r["steps"] == 5 and r["frames"] == 1
