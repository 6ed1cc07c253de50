"""Timing helpers shared by the benchmark scripts: the episode loops they time and the median
rate over timed rounds after a warm-up."""
import statistics
import time


def median_rate(rounds, units, fn):
    """Median of `units` per second over `rounds` timed calls of `fn`, after one warm-up call."""
    fn()
    rates = []
    for _ in range(rounds):
        t = time.perf_counter()
        fn()
        rates.append(units / (time.perf_counter() - t))
    return statistics.median(rates)


def interleaved(rounds, units, f, g):
    """`median_rate` of `f` and of `g`, their rounds alternating so that both see the same load."""
    f(), g()
    a, b = [], []
    for _ in range(rounds):
        t = time.perf_counter(); f(); a.append(units / (time.perf_counter() - t))
        t = time.perf_counter(); g(); b.append(units / (time.perf_counter() - t))
    return statistics.median(a), statistics.median(b)


def single_loop(env, actions):
    """A run of `actions` through a gymnasium env from seed 0, resetting when an episode ends."""
    def run():
        env.reset(seed=0)
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
    return run


def vector_loop(envs, actions):
    """A run of batched `actions` through a vector env from seed 0 (it resets its own envs)."""
    def run():
        envs.reset(seed=0)
        for a in actions:
            envs.step(a)
    return run


def serial_rollouts(env, rollouts, steps, act):
    """`rollouts` episodes of at most `steps` control steps through one env, episode r from
    seed r, `act(obs)` choosing each action; returns the control steps run."""
    n = 0
    for r in range(rollouts):
        obs, _ = env.reset(seed=r)
        for _ in range(steps):
            obs, _, term, trunc, _ = env.step(act(obs))
            n += 1
            if term or trunc:
                break
    return n
