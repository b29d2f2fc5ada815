"""Order switching of active contacts (Scene.order_scope = "cluster", paper Fig. 5) and the
stepper's set_orders underneath it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import gamma

from fode import CaputoStepper
from fode.scenes import simulate
from fode.scenes.paper import switching_scene


@pytest.mark.parametrize("history", ["direct", "soe"])
def test_set_orders_reinterprets_the_whole_history_at_the_new_order(history):
    # D^a w = 1 from t* = 0.3125: w = (t - t*)^a / Gamma(1 + a) for whichever order holds now
    def fun(t, y):
        return np.array([-y[0]] + ([1.0] if y.size > 1 else []))

    st = CaputoStepper(fun, 0.0, [1.0], 1.0, history=history)
    for _ in range(20):
        st.step(1 / 64)
    ts = st.t
    st.add_component(0.0, 0.4)
    for _ in range(20):
        st.step(1 / 64)
    assert st.y[1] == pytest.approx((st.t - ts) ** 0.4 / gamma(1.4), rel=1e-9)
    st.set_orders([1], [0.7])
    assert st.alpha[1] == 0.7 and st.lower_terminal[1] == ts
    assert st.y[1] == pytest.approx((st.t - ts) ** 0.7 / gamma(1.7), rel=1e-9)
    for _ in range(20):
        st.step(1 / 64)
    assert st.y[1] == pytest.approx((st.t - ts) ** 0.7 / gamma(1.7), rel=1e-9)
    with pytest.raises(ValueError, match="fractional orders only"):
        st.set_orders([0], [0.5])


def test_cluster_scope_breaks_the_cohesive_pair_as_in_fig5():
    per_contact = simulate(switching_scene(order_scope="contact"), 0.12)
    per_cluster = simulate(switching_scene(order_scope="cluster"), 0.12)
    pair = [c for c in per_contact.contacts if (c.i, c.j) == (0, 1)]
    assert len(pair) == 1 and pair[0].order == 0.45 and pair[0].t_off is None  # stays bonded
    pair = [c for c in per_cluster.contacts if (c.i, c.j) == (0, 1)][0]
    third = [c for c in per_cluster.contacts if (c.i, c.j) == (1, 2)][0]
    assert third.order == 0.05
    assert pair.order_changes == [(pytest.approx(third.t_on), 0.05)]
    assert pair.t_off is not None and pair.t_off > third.t_on  # the cluster breaks
    assert any(e.kind == "order-change" for e in per_cluster.events)
    assert per_cluster.energy_error < 1e-4


def test_order_scope_is_validated():
    from fode.scenes.model import Scene

    scene = switching_scene()
    with pytest.raises(ValueError, match="order_scope"):
        Scene(scene.particles, scene.particle_law, gravity=scene.gravity, order_scope="pair")


def test_overlaps_beyond_the_model_range_are_reported():
    from fode.scenes.paper import stack_scene

    creeping = simulate(stack_scene(0.9, 0.0), 0.25)
    assert creeping.warnings and all("x the radius" in w for w in creeping.warnings)
    assert creeping.summary()["warnings"] == creeping.warnings
    bouncing = simulate(stack_scene(0.3, 5e-4), 0.25)
    assert bouncing.warnings == []
