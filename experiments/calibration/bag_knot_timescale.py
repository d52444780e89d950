"""How the knot's three time-scale constants were chosen (run: python experiments/calibration/bag_knot_timescale.py).

The kinematic bag model (hrljax/envs/bag_shake) has three constants with no physical
reference value: the slip mobility ``c``, the spring-back time ``tau`` and the swing
damping ``zeta``. They are chosen here, once, against two *qualitative* statements of the
knot paper (Sec. IV), never against its reported times or rewards:

  A. a random shaking policy rarely opens the knot within the 100-action horizon
     ("in the first four learning episodes no items fell"): at most 15 % of episodes;
  B. sustained shaking along Y (the knot axis, Y+3 <-> Y-3) opens it reliably: at least
     90 % of episodes.

Among the grid points that satisfy both, the one with the largest margin
``min(0.15 - P(random opens), P(Y shaking opens) - 0.90)`` is taken. The other policies
(smaller Y amplitudes, X, Z) are printed for the record; they are not used to choose.
The printed table is copied into docs/modelling.md.
"""

from __future__ import annotations

import itertools
import sys

import jax
import jax.numpy as jnp

from hrljax.envs.bag_shake import grid
from hrljax.envs.bag_shake.kinematic import KinematicBagShake

EPISODES = 500
GRID = {"slip_mobility": [40.0, 60.0, 80.0, 120.0], "relax_time_s": [0.5, 1.0, 2.0], "swing_damping": [0.1, 0.2, 0.3]}
POLICIES = {"random": None, "Y3": (1, 3), "Y2": (1, 2), "Y1": (1, 1), "X3": (0, 3), "Z3": (2, 3)}


def main(episodes: int = EPISODES) -> None:
    env = KinematicBagShake({})
    base = env.schema.leaves()
    legal = jnp.asarray(grid.LEGAL)

    def episode(key, params, a, b, random):
        _, st = env.reset(jax.random.fold_in(key, 0), params)

        def body(st, t):
            rand = jax.random.categorical(jax.random.fold_in(key, t + 1), jnp.where(legal[st.pos], 0.0, -jnp.inf))
            act = jnp.where(random, rand, jnp.where(st.pos == a, b, a))
            _, st, _, _, _ = env.step(None, st, act, params)
            return st, None

        st, _ = jax.lax.scan(body, st, jnp.arange(env.max_steps))
        return st.opened, jnp.where(st.opened, st.open_s, jnp.inf)

    run = jax.jit(jax.vmap(episode, in_axes=(0, None, None, None, None)))
    keys = jax.random.split(jax.random.key(2026), episodes)
    rows = []
    for values in itertools.product(*GRID.values()):
        p = dict(base, **{k: jnp.float32(v) for k, v in zip(GRID, values)})
        res = {}
        for name, pol in POLICIES.items():
            if pol is None:
                a = b = 0
            else:
                a, b = grid.state_index(pol[0], pol[1]), grid.state_index(pol[0], -pol[1])
            opened, t_open = run(keys, p, a, b, pol is None)
            res[name] = (float(opened.mean()), float(jnp.median(t_open)))
        margin = min(0.15 - res["random"][0], res["Y3"][0] - 0.90)
        rows.append((values, res, margin))
        cells = "  ".join(f"{n} {r[0]:.2f}/{r[1]:.1f}s" for n, r in res.items())
        print(f"c={values[0]:5.0f} tau={values[1]:3.1f} zeta={values[2]:3.1f}  margin {margin:+.3f}  {cells}", flush=True)
    ok = [r for r in rows if r[2] >= 0]
    if not ok:
        print("no grid point satisfies both constraints")
        sys.exit(1)
    best = max(ok, key=lambda r: r[2])
    print("chosen:", dict(zip(GRID, best[0])), "margin", round(best[2], 3))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else EPISODES)
