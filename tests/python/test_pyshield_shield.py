"""`pyshield.Shield` on a user's own loop: it keeps the task, reports, and refuses bad input."""

from __future__ import annotations

import numpy as np
import pyshield
import pytest

SPEC = "G[0,210] F[0,90] (charger1 | charger2)"
REGIONS = {
    "charger1": {"radius": 0.5, "v_max": 0.03},
    "charger2": {"radius": 0.5, "v_max": 0.03},
}


def make(mode: str = "exact") -> pyshield.Shield:
    return pyshield.Shield(SPEC, REGIONS, u_max=0.2, d_max=0.04, mode=mode)


def shuttle(t: int, a: np.ndarray, b: np.ndarray, speed: float) -> np.ndarray:
    """Position at time t of a point shuttling a -> b -> a at `speed` per step."""
    length = np.linalg.norm(b - a)
    s = (t * speed) % (2 * length)
    s = s if s <= length else 2 * length - s
    return a + (b - a) * (s / length)


@pytest.mark.parametrize("mode", ["exact", "cbf-qp"])
def test_a_greedy_learner_keeps_the_task_under_the_shield(mode: str) -> None:
    """Our own loop, not the simulator's: the learner runs at (2, 8), the chargers shuttle, and
    the STL monitor judges the real trajectory."""
    rng = np.random.default_rng(3)
    shield = make(mode)
    ends = [
        (np.array([1.0, 1.5]), np.array([9.0, 1.5])),
        (np.array([8.5, 9.0]), np.array([8.5, 1.0])),
    ]
    centres = lambda t: np.array([shuttle(t, a, b, 0.03) for a, b in ends])  # noqa: E731
    x = np.array([2.0, 2.0])
    assert shield.reset(x, centres(0)) >= 0
    xs, cs = [x.copy()], [centres(0)]
    intervened = 0
    for t in range(300):
        goal = np.array([2.0, 8.0]) - x
        u_rl = goal / max(np.linalg.norm(goal), 1e-9) * 0.2
        vel = centres(t) - centres(max(t - 1, 0))
        u, info = shield.filter(x, u_rl, centres(t), vel, t)
        assert u.shape == (2,) and np.linalg.norm(u) <= 0.2 + 1e-9
        np.testing.assert_allclose(u - u_rl, info["u_cbf"], atol=1e-12)
        assert set(info) >= {"barrier", "slack", "intervened", "feasible", "event", "deadline"}
        intervened += info["intervened"]
        d = rng.normal(size=2)
        x = x + u + 0.04 * d / np.linalg.norm(d) * rng.uniform()
        xs.append(x.copy())
        cs.append(centres(t + 1))
    assert intervened > 0
    xs_a, cs_a = np.array(xs), np.array(cs)
    # Membership signals as the simulator defines them: radius - distance.
    signals = {
        name: 0.5 - np.linalg.norm(xs_a - cs_a[:, k], axis=1) for k, name in enumerate(REGIONS)
    }
    assert pyshield.parse(
        SPEC.replace("charger1", "charger1 > 0").replace("charger2)", "charger2 > 0)")
    ).satisfied_at(signals, 0)


def test_info_names_the_current_event() -> None:
    shield = make()
    shield.reset([5.0, 5.0], [[1.0, 1.5], [8.5, 9.0]])
    _, info = shield.filter([5.0, 5.0], [0.0, 0.0], [[1.0, 1.5], [8.5, 9.0]], np.zeros((2, 2)), 0)
    ev = info["event"]
    assert ev["region"] in REGIONS and ev["engagement"] == "approach"
    assert info["deadline"] == ev["deadline"] <= 90
    assert shield.plan and shield.plan[0]["region"] == ev["region"]
    assert shield.region_names == list(REGIONS)
    assert shield.mode == "exact"


def test_shield_errors_are_typed() -> None:
    shield = make()
    with pytest.raises(pyshield.StateError, match="not been reset"):
        shield.filter([0, 0], [0, 0], np.zeros((2, 2)), np.zeros((2, 2)), 0)
    with pytest.raises(pyshield.StateError):
        shield.barrier([0, 0])
    shield.reset([5.0, 5.0], [[1.0, 1.5], [8.5, 9.0]])
    with pytest.raises(pyshield.InputError, match="non-finite"):
        shield.filter([5, 5], [float("nan"), 0], [[1.0, 1.5], [8.5, 9.0]], np.zeros((2, 2)), 0)
    with pytest.raises(pyshield.InputError, match=r"expected an array of shape \(2, 2\)"):
        shield.filter([5, 5], [0, 0], [[1.0, 1.5]], np.zeros((2, 2)), 0)
    with pytest.raises(pyshield.InputError, match=r"shape \(2,\)"):
        shield.reset([5.0, 5.0, 1.0], [[1.0, 1.5], [8.5, 9.0]])
    with pytest.raises(pyshield.SpecError, match="unknown region 'charger3'") as info:
        pyshield.Shield("F[0,5] charger3", REGIONS, u_max=0.2, d_max=0.04)
    assert info.value.start == 7 and info.value.end == 15
    with pytest.raises(pyshield.ParameterError, match="d_max"):
        pyshield.Shield(SPEC, REGIONS, u_max=0.2, d_max=0.3)
    with pytest.raises(pyshield.ParameterError, match="mode"):
        pyshield.Shield(SPEC, REGIONS, u_max=0.2, d_max=0.04, mode="fast")
    with pytest.raises(pyshield.ParameterError, match="qp_margin: -0.1 must be non-negative"):
        pyshield.Shield(SPEC, REGIONS, u_max=0.2, d_max=0.04, qp_margin=-0.1)
    with pytest.raises(pyshield.ParameterError, match="leaves nothing of region"):
        pyshield.Shield(SPEC, REGIONS, u_max=0.2, d_max=0.04, qp_margin=5.0)
    with pytest.raises(pyshield.InputError, match="unknown key 'radus'"):
        pyshield.Shield(
            SPEC, {"charger1": {"radus": 1}, "charger2": {"radius": 1}}, u_max=0.2, d_max=0.0
        )
    with pytest.raises(pyshield.STLSyntaxError):
        pyshield.Shield("F[0,5 charger1", REGIONS, u_max=0.2, d_max=0.04)


def test_a_step_back_in_time_is_a_state_error() -> None:
    s = pyshield.Shield(
        "F[0,50] charger1",
        regions={"charger1": {"radius": 0.5, "v_max": 0.03}},
        u_max=0.2,
        d_max=0.04,
    )
    s.reset([1.2, 1.5], [[1.0, 1.5]])
    s.filter([1.2, 1.5], [0.0, 0.0], [[1.0, 1.5]], [[0.0, 0.0]], 3)
    with pytest.raises(pyshield.StateError, match="t = 2 is before the last step's t = 3"):
        s.filter([1.2, 1.5], [0.0, 0.0], [[1.0, 1.5]], [[0.0, 0.0]], 2)


def test_region_errors_say_what_is_wrong_with_the_region() -> None:
    with pytest.raises(pyshield.ParameterError, match="shape sizes must be positive"):
        pyshield.Shield(
            "F[0,50] charger1",
            regions={"charger1": {"radius": -0.5, "v_max": 0.03}},
            u_max=0.2,
            d_max=0.04,
        )
    with pytest.raises(pyshield.ParameterError, match="v_max = -1 must be a non-negative speed"):
        pyshield.Shield(
            "F[0,50] charger1",
            regions={"charger1": {"radius": 0.5, "v_max": -1.0}},
            u_max=0.2,
            d_max=0.04,
        )


def test_a_spec_outside_the_proof_is_refused_unless_best_effort_is_asked_for() -> None:
    """A crate to avoid that can drift onto the dock to visit: the exact shield cannot prove
    both, says why (naming both regions), and runs it when asked for best effort."""
    spec = "F[0,150] dock & G[0,199] !crate"
    regions = {"dock": {"radius": 0.6}, "crate": {"radius": 0.8, "v_max": 0.01}}
    shield = pyshield.Shield(spec, regions, u_max=0.25, d_max=0.05)
    with pytest.raises(pyshield.SpecError) as err:
        shield.reset([2.0, 2.0], [[7.0, 7.0], [6.0, 6.0]])
    assert (
        err.value.limitations
        and "'crate'" in err.value.limitations[0]
        and "'dock'" in err.value.limitations[0]
    )
    assert "best-effort" in str(err.value)
    best = pyshield.Shield(spec, regions, u_max=0.25, d_max=0.05, guarantee="best-effort")
    best.reset([2.0, 2.0], [[7.0, 7.0], [6.0, 6.0]])
    assert best.guarantee == "best-effort" and best.limitations
    # Far apart, it is proven.
    proven = pyshield.Shield(spec, regions, u_max=0.25, d_max=0.05)
    assert proven.reset([2.0, 2.0], [[7.0, 7.0], [2.0, 8.0]]) >= 0
    assert proven.guarantee == "proven" and proven.limitations == []
    with pytest.raises(pyshield.ParameterError, match="guarantee"):
        pyshield.Shield(spec, regions, u_max=0.25, d_max=0.05, guarantee="sure")


@pytest.mark.parametrize("mode", ["cbf-qp", "none"])
def test_the_shields_that_prove_nothing_say_so(mode: str) -> None:
    """Only the exact shield proves anything in discrete time; the others report 'none', as
    the CLI's summary does, whatever the proof's conditions."""
    shield = make(mode)
    assert shield.reset([2.0, 2.0], [[1.0, 1.5], [8.5, 9.0]]) >= 0
    assert shield.guarantee == "none"
    assert make("exact").guarantee == "proven"


def test_a_scene_in_millimetres_a_billion_metres_out_is_shielded_as_in_metres() -> None:
    """The shield computes in a frame of its own (origin near the scene, lengths in steps): the
    same loop written in millimetres around 1e12 mm gives the same actions, in its units, and
    the same barriers as in metres at the origin. Its margin must cover the coordinates'
    resolution there: the default is refused, naming the floor."""
    ends = [
        (np.array([1.0, 1.5]), np.array([9.0, 1.5])),
        (np.array([8.5, 9.0]), np.array([8.5, 1.0])),
    ]

    def run(scale: float, offset: float, margin: float) -> tuple[np.ndarray, np.ndarray]:
        regions = {k: {"radius": 0.5 * scale, "v_max": 0.03 * scale} for k in REGIONS}
        shield = pyshield.Shield(
            SPEC,
            regions,
            u_max=0.2 * scale,
            d_max=0.04 * scale,
            margin=margin * scale,
            origin=(offset + 5 * scale, offset + 5 * scale),
        )
        rng = np.random.default_rng(5)

        def centres(t: int) -> np.ndarray:
            return np.array([shuttle(t, a, b, 0.03) for a, b in ends]) * scale + offset

        x = np.array([2.0, 2.0]) * scale + offset
        assert shield.reset(x, centres(0)) >= 0
        actions, barriers = [], []
        for t in range(300):
            goal = np.array([2.0, 8.0]) * scale + offset - x
            u_rl = goal / np.linalg.norm(goal) * 0.2 * scale
            vel = centres(t) - centres(max(t - 1, 0))
            u, info = shield.filter(x, u_rl, centres(t), vel, t)
            actions.append(u / scale)
            barriers.append(info["barrier"])
            d = rng.normal(size=2)
            x = x + u + 0.04 * scale * d / np.linalg.norm(d) * rng.uniform()
        return np.array(actions), np.array(barriers)

    metres, b_metres = run(1.0, 0.0, 2e-6)
    far, b_far = run(1000.0, 1e12, 2e-6)
    # The loop's own positions around 1e12 mm round to 1.2e-4 mm per step, so the two runs
    # drift apart by a few micrometres: the shield's decisions follow, no more.
    np.testing.assert_allclose(far, metres, atol=1e-4)
    np.testing.assert_allclose(b_far, b_metres, atol=1e-3)
    # The default margin (1e-9 of the step's length) is below what 1e12 mm can resolve.
    regions = {k: {"radius": 500.0, "v_max": 30.0} for k in REGIONS}
    shield = pyshield.Shield(SPEC, regions, u_max=200.0, d_max=40.0, origin=(1e12, 1e12))
    with pytest.raises(pyshield.ParameterError, match="below the rounding floor"):
        shield.reset(
            np.array([1e12 + 2000.0, 1e12 + 2000.0]),
            np.array([[1e12 + 1000.0, 1e12 + 1500.0], [1e12 + 8500.0, 1e12 + 9000.0]]),
        )


def test_envelopes_let_chargers_on_roads_pass_a_pillar() -> None:
    """Case 1's chargers with a pillar to avoid between their roads: proven when the shield
    knows the roads, refused (naming both regions) when a charger might go anywhere; a centre
    given off its road, and envelopes that are not convex sets, are refused."""
    spec = "G[0,210] F[0,90] (charger1 | charger2) & G[0,300] !pillar"
    roads = {
        "charger1": {"type": "segment", "from": [1.0, 1.5], "to": [9.0, 1.5]},
        "charger2": {"type": "segment", "from": [8.5, 9.0], "to": [8.5, 1.0]},
    }

    def regions(with_roads: bool) -> dict[str, dict[str, object]]:
        out: dict[str, dict[str, object]] = {
            name: {"radius": 0.5, "v_max": 0.03} for name in ("charger1", "charger2")
        }
        if with_roads:
            for name, road in roads.items():
                out[name]["envelope"] = road
        out["pillar"] = {"radius": 0.6}
        return out

    centres = [[1.0, 1.5], [8.5, 9.0], [4.5, 5.5]]
    shield = pyshield.Shield(spec, regions(True), u_max=0.2, d_max=0.04)
    assert shield.reset([1.0, 2.0], centres) >= 0 and shield.guarantee == "proven"
    with pytest.raises(pyshield.SpecError) as err:
        pyshield.Shield(spec, regions(False), u_max=0.2, d_max=0.04).reset([1.0, 2.0], centres)
    assert any("'pillar'" in m and "'charger1'" in m for m in err.value.limitations)
    off = [[1.0, 1.5], [8.0, 9.0], [4.5, 5.5]]
    with pytest.raises(pyshield.InputError, match="outside its envelope"):
        shield.reset([1.0, 2.0], off)
    bad = regions(True)
    bad["charger1"]["envelope"] = {"type": "polygon", "points": [[0, 0], [1, 0], [2, 0]]}
    with pytest.raises(pyshield.ParameterError, match="envelope"):
        pyshield.Shield(spec, bad, u_max=0.2, d_max=0.04)
    bad["charger1"]["envelope"] = {"type": "circle", "radius": 1.0}
    with pytest.raises(pyshield.InputError, match="unknown type 'circle'"):
        pyshield.Shield(spec, bad, u_max=0.2, d_max=0.04)
