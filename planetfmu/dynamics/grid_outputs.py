"""Outputs on a uniform time grid, from the modal states at the switching instants.

Between two events (the start of a call and each switching instant) the
state of one segment k evolves as z(t) = exp(lambda_k (t - t_e)) z_e.  On a
uniform grid t_j = t0 + j*dt, the samples after event e are therefore
z_e * exp(lambda_k (t_{j_e} - t_e)) * exp(lambda_k * n*dt), n = j - j_e: one
exponential per event and mode, times a table of exp(lambda_k * n*dt) that
depends on the segment and dt only and is kept with the modal data.  The
same holds for the means over the grid's intervals, whose kernel is
exp(lambda_k n*dt) (exp(lambda_k dt) - 1) / lambda_k; the at most two
intervals of each event that a switching instant cuts are integrated piece
by piece.  This replaces one complex exponential per sample and mode (the
cost of the general path in :mod:`.track`) by products, and all events of a
call are handled by one batched matrix product.

The results equal the general path's to round-off (tests/test_engine.py).
"""

from __future__ import annotations

import numpy as np

from .channels import output_product

__all__ = ["grid_points", "grid_means", "uniform_grid", "integrate_growth", "MAX_TABLE"]

#: Longest table of exp(lambda*n*dt) kept per segment (rows); longer spans take the general path.
MAX_TABLE = 1024
_TABLES = 32  # tables kept per modal data set (one per grid spacing in use)
_FEW_EVENTS = 48  # up to this many events, one batched product beats one product per segment
_LONG_SPAN = 24  # grid points per event from which one real product per event beats forming the modal amplitudes


def integrate_growth(difference: np.ndarray, lam: np.ndarray, width) -> np.ndarray:
    """The integral (exp(lam*b) - exp(lam*a))/lam (s) from its numerator ``difference``.

    Where lam = 0 (the exciter of a constant error, or every exciter at rest;
    .excitation) the integral is the width b - a, ``width`` (broadcast).
    """
    zero = lam == 0
    if not np.any(zero):
        return difference / lam
    return np.where(zero, width, difference / np.where(zero, 1.0, lam))


def uniform_grid(values: np.ndarray) -> tuple[float, float] | None:
    """(start, spacing) if ``values`` are start + j*spacing to 1e-9 of the spacing, else None.

    Computed grids (k/fs) differ from start + j*spacing by round-off of the
    largest value, far below 1e-9 of the spacing, and moving a sample by that
    much changes an output by less than 1e-12 of its amplitude.
    """
    if values.size < 2:
        return None
    spacing = (values[-1] - values[0]) / (values.size - 1)
    if not spacing > 0:
        return None
    grid = values[0] + np.arange(values.size) * spacing
    if np.max(np.abs(values - grid)) > 1e-9 * spacing:
        return None
    return float(values[0]), float(spacing)


def _table(dyn, spacing: float, rows: int, kind: str) -> np.ndarray | None:
    """(U, rows, width) table of exp(lambda n dt) ("points") or its interval kernel ("means").

    One per distinct stiffness state (``dyn.segment_state`` maps segments to
    them): a fault's period has many segments but few states.
    """
    if rows > MAX_TABLE:
        return None
    tables = dyn.grid_tables
    key = (kind, spacing)
    table = tables.get(key)
    if table is None or table.shape[1] < rows:
        size = max(rows, 2 * (0 if table is None else table.shape[1]), 8)
        size = min(size, MAX_TABLE)
        lam = dyn.state_pad_lam  # (U, width), per distinct stiffness state; padding lambda = 1 with weight 0
        n = np.arange(size) * spacing
        table = np.exp(n[None, :, None] * lam[:, None, :])
        if kind == "means":
            table = table * integrate_growth(np.expm1(lam * spacing), lam, spacing)[:, None, :]
        if len(tables) >= _TABLES:
            tables.pop(next(iter(tables)))
        tables[key] = table
    return table


def _event_coefficients(dyn, event_segs, event_states, offsets):
    """Modal weights per event at its first grid point: (E, width) complex."""
    lam = dyn.pad_lam[event_segs]
    states = np.take_along_axis(event_states, dyn.pad_index[event_segs], axis=1) * dyn.pad_weight[event_segs]
    return states * np.exp(offsets[:, None] * lam)


def _batched(dyn, table, event_segs, coefficients, counts) -> np.ndarray:
    """Rows n < counts[e] of table[k_e] * coefficients[e], contracted with the outputs, stacked.

    The output of event e at its grid point n is Re sum_w K[n, w] c_e[w] P[w, o]
    (K the segment's kernel table, c_e the event's modal weights, P the
    segment's output map).  Spans of few grid points: the modal amplitudes
    K[n, w] c_e[w] of all events of a segment, then one product with P.  Long
    spans (the acquisition's fine grid): with Q_e = c_e P, one real product
    [Re K, Im K] @ [Re Q_e; -Im Q_e] per event, half the arithmetic, and the
    modal amplitudes at every grid point are never formed.
    """
    rows = int(counts.max())
    outputs = dyn.pad_out.shape[2]
    event_states = dyn.segment_state[event_segs]
    if event_segs.size <= _FEW_EVENTS:  # a short call: one batched product, no loop over states
        modal = table[event_states, :rows] * coefficients[:, None, :]  # (E, rows, width)
        values = output_product(modal, dyn.pad_out[event_segs], dyn.public_outputs).real
        return values[np.arange(rows)[None, :] < counts[:, None]]
    values = np.empty((event_segs.size, rows, outputs))
    long_spans = rows >= _LONG_SPAN
    if long_spans:
        weighted = coefficients[:, :, None] * dyn.pad_out[event_segs]  # (E, width, outputs): Q_e
        stacked = np.concatenate([weighted.real, -weighted.imag], axis=1)  # (E, 2*width, outputs)
    for u in np.unique(event_states):
        events = np.nonzero(event_states == u)[0]
        kernel = table[u, :rows]
        if long_spans:
            real_kernel = np.concatenate([kernel.real, kernel.imag], axis=1)  # (rows, 2*width)
            values[events] = output_product(real_kernel[None, :, :], stacked[events], dyn.public_outputs)
        else:
            # Modal amplitudes at every grid point of these events, then one product with the output map.
            modal = kernel[None, :, :] * coefficients[events][:, None, :]  # (E_u, rows, width)
            product = output_product(modal.reshape(-1, modal.shape[2]), dyn.state_pad_out[u], dyn.public_outputs)
            values[events] = product.real.reshape(events.size, rows, outputs)
    keep = np.arange(rows)[None, :] < counts[:, None]
    return values[keep]


def _spans(event_times, duration):
    ends = np.append(event_times[1:], duration)
    return event_times, ends


def grid_points(dyn, torque, start, spacing, count, duration, event_times, event_segs, event_states):
    """Point values at t_j = start + j*spacing, j < count, or None if a span is too long for the tables.

    A sample on a switching instant takes the segment that starts there; the
    last event's span includes ``duration``.
    """
    # First sample index of each event: t_j >= t_e (to round-off: a sample on an event belongs to it).
    first = np.ceil((event_times - start) / spacing - 1e-9).astype(np.int64)
    first = np.clip(first, 0, count)
    last = np.append(first[1:], count)
    counts = last - first
    if counts.max() > MAX_TABLE:
        return None
    table = _table(dyn, spacing, int(counts.max()), "points")
    if table is None:
        return None
    used = counts > 0
    segs, firsts = event_segs[used], first[used]
    offsets = start + firsts * spacing - event_times[used]
    coefficients = _event_coefficients(dyn, segs, event_states[used], offsets)
    values = _batched(dyn, table, segs, coefficients, counts[used])
    values += np.repeat(dyn.out_eq[segs] * torque, counts[used], axis=0)
    return values


def grid_means(dyn, torque, start, spacing, count, duration, event_times, event_segs, event_states):
    """Means over [start + j*spacing, start + (j+1)*spacing], j < count, or None (spans too long)."""
    end_grid = start + count * spacing
    t0, t1 = _spans(event_times, duration)
    t0, t1 = np.maximum(t0, start), np.minimum(t1, end_grid)
    # Whole intervals of each event: j_e <= j < l_e.
    whole_first = np.ceil((t0 - start) / spacing - 1e-9).astype(np.int64)
    whole_last = np.floor((t1 - start) / spacing + 1e-9).astype(np.int64)
    whole_first = np.clip(whole_first, 0, count)
    whole_last = np.clip(whole_last, 0, count)
    counts = np.maximum(whole_last - whole_first, 0)
    if counts.max() > MAX_TABLE:
        return None
    integral = np.zeros((count, dyn.out_eq.shape[1]))
    used = counts > 0
    if used.any():
        table = _table(dyn, spacing, int(counts.max()), "means")
        if table is None:
            return None
        segs = event_segs[used]
        offsets = start + whole_first[used] * spacing - event_times[used]
        coefficients = _event_coefficients(dyn, segs, event_states[used], offsets)
        values = _batched(dyn, table, segs, coefficients, counts[used])
        values += np.repeat(dyn.out_eq[segs] * (torque * spacing), counts[used], axis=0)
        n_used = counts[used]
        index = np.arange(n_used.sum()) - np.repeat(np.cumsum(n_used) - n_used, n_used) + np.repeat(whole_first[used], n_used)
        integral[index] = values
    # Pieces of intervals that a switching instant cuts: before the first whole
    # interval of an event, and after its last (one piece if the span is shorter).
    edge_first = start + whole_first * spacing
    edge_last = start + whole_last * spacing
    short = whole_first > whole_last
    a = np.concatenate([t0, np.where(short, t1, edge_last)])
    b = np.concatenate([np.where(short, t1, np.minimum(edge_first, t1)), t1])
    a[: t0.size] = t0
    e = np.concatenate([np.arange(t0.size), np.arange(t0.size)])
    keep = (b - a > 1e-12 * spacing) & (t1[e] > t0[e])
    keep[t0.size :] &= ~short  # a short span is the first piece alone
    if keep.any():
        a, b, e = a[keep], b[keep], e[keep]
        segs = event_segs[e]
        lam = dyn.pad_lam[segs]
        states = np.take_along_axis(event_states[e], dyn.pad_index[segs], axis=1) * dyn.pad_weight[segs]
        grow = integrate_growth(np.exp((b - event_times[e])[:, None] * lam) - np.exp((a - event_times[e])[:, None] * lam),
                                lam, (b - a)[:, None])
        piece = _einsum_outputs(states * grow, dyn.pad_out[segs], dyn.public_outputs).real
        piece += (b - a)[:, None] * (dyn.out_eq[segs] * torque)
        interval = np.clip(np.floor(((a + b) / 2 - start) / spacing).astype(np.int64), 0, count - 1)
        np.add.at(integral, interval, piece)
    return integral / spacing


def _einsum_outputs(states: np.ndarray, maps: np.ndarray, public: int) -> np.ndarray:
    """einsum("pw,pwo->po"), the public channels apart from the internal ones (as :func:`.channels.output_product`)."""
    if maps.shape[-1] == public:
        return np.einsum("pw,pwo->po", states, maps)
    return np.concatenate(
        [np.einsum("pw,pwo->po", states, maps[..., :public]), np.einsum("pw,pwo->po", states, maps[..., public:])], axis=-1
    )
