"""The compiled bookkeeping of a batch of changes: ids looked up, rows freed and filled, table
entries removed and put.

Each kernel does in one call what :mod:`motes.ecs.particle_store` and :mod:`motes.ecs.tables`
once did in a dozen or two numpy calls, so that a changing frame's fixed work is a few calls
and then what changed (a numpy call on a hundred rows costs about as much as the work on them;
docs/speed.md has the figures). They write exactly what those numpy calls wrote, in the same
order, so nothing of a world's layout (which row a particle gets, which slot an entry takes) and
no bit of its state differs.

Arrays are the store's and the tables' own (not views of the rows in use); callers grow them
first, so no kernel allocates more than its result. A kernel takes the arrays of one owner as
one tuple (the store's, a table's, a batch's), unpacked at its top: numba types a plain tuple at
a call as fast as loose arrays (benchmarks/kernel_calls.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# The kinds of id, as in motes.ecs.particle_store (kept here as literals numba folds; store imports
# this module, not the other way round).
_GONE, _PARTICLE, _PENDING, _PENDING_PARTICLE = 0, 1, 4, 6


@njit(cache=True, nogil=True)
def kinds_of(ids, kind, next_id):
    """The kind of each id (int8 (n,)); ids outside [1, next_id) are GONE."""
    out = np.zeros(ids.shape[0], dtype=np.int8)
    for i in range(ids.shape[0]):
        entity = ids[i]
        if 0 < entity < next_id:
            out[i] = kind[entity]
    return out


@njit(cache=True, nogil=True)
def particle_rows(ids, kind, index, next_id):
    """The rows of ``ids`` (int64 (n,)) if every one is a particle, else None."""
    rows = np.empty(ids.shape[0], dtype=np.int64)
    for i in range(ids.shape[0]):
        entity = ids[i]
        if not (0 < entity < next_id) or kind[entity] != _PARTICLE:
            return None
        rows[i] = index[entity]
    return rows


@njit(cache=True, nogil=True)
def mark_despawns(ids, kind, next_id, marked):
    """Check a despawn of ``ids`` and mark them (``marked``, uint8 per id) if it is allowed.

    An id is allowed if it was made and is not gone, is not marked already (a despawn queued)
    and appears once. Returns (the index in ``ids`` of the first id that is not allowed, -1 if
    all are; how many of them are queued spawns). Every id is marked if all are allowed, else
    none is.
    """
    bad = -1
    queued = 0
    done = 0
    for i in range(ids.shape[0]):
        entity = ids[i]
        if not (0 < entity < next_id) or kind[entity] == _GONE or marked[entity] != 0:
            bad = i
            break
        marked[entity] = 1
        k = kind[entity]
        if k in (_PENDING, _PENDING_PARTICLE):
            queued += 1
        done = i + 1
    if bad >= 0:
        for i in range(done):
            marked[ids[i]] = 0
    return bad, queued


@njit(cache=True, nogil=True)
def replace_rows(gone, new, store, next_id, free_count, rows_in_use):
    """Despawn the particles ``gone`` (ids, int64 (k,), unique, any order: their rows become
    holes, their despawn marks are cleared), then give the ``new`` particles rows; either may be
    empty. Returns (True, the rows changed, int64 (k + n,): those of ``gone``, then those
    given), or (False, empty) having changed nothing if some id of ``gone`` is no particle. The
    caller moves its counters, and grew ``free`` and the columns first.

    ``new``: (ids int64 (n,), position float64 (n, 3) m, velocity (n, 3) m/s, mass (n,) kg, inf
    immovable, born (n,) or (1,) for all, s). ``store``: the store's own arrays (kind, index and
    marked, by id, for ids below ``next_id``; row_entity, position, velocity, force, born, mass,
    inverse_mass, inverse_mass_xyz, by row; free, the stack of holes, ``free_count`` deep). A
    freed row is inert: its id GONE, zero state, inverse mass 0, mass inf; the freed rows go on
    the stack ascending (so their order changes nothing), and the new particles take holes
    first, the most recently freed first, then new rows from ``rows_in_use``.
    """
    ids, position, velocity, mass, born = new
    kind, index, marked = store[:3]
    row_entity, x, v, f, birth, m, inverse_mass, inverse_mass_xyz, free = store[3:]
    k, n = gone.shape[0], ids.shape[0]
    changed = np.empty(k + n, dtype=np.int64)
    for i in range(k):  # (particle_rows, without its optional result)
        entity = gone[i]
        if not (0 < entity < next_id) or kind[entity] != _PARTICLE:
            return False, changed[:0]
        changed[i] = index[entity]
    freed = changed[:k]
    for i in range(k):
        r = freed[i]
        entity = gone[i]
        marked[entity] = 0
        kind[entity] = _GONE
        index[entity] = -1
        row_entity[r] = -1
        for c in range(3):
            x[r, c] = 0.0
            v[r, c] = 0.0
            f[r, c] = 0.0
            inverse_mass_xyz[r, c] = 0.0
        birth[r] = 0.0
        m[r] = np.inf
        inverse_mass[r] = 0.0
    free[free_count : free_count + k] = np.sort(freed)
    free_count += k
    reused = min(n, free_count)
    rows = changed[k:]
    for i in range(reused):
        rows[i] = free[free_count - 1 - i]
    for i in range(reused, n):
        rows[i] = rows_in_use + i - reused
    every = born.shape[0] == 1
    for i in range(n):
        r = rows[i]
        for c in range(3):
            x[r, c] = position[i, c]
            v[r, c] = velocity[i, c]
            f[r, c] = 0.0
        birth[r] = born[0] if every else born[i]
        row_entity[r] = ids[i]
        mass_i = mass[i]
        m[r] = mass_i
        inverse = 0.0 if np.isinf(mass_i) else 1.0 / mass_i
        inverse_mass[r] = inverse
        for c in range(3):
            inverse_mass_xyz[r, c] = inverse
        kind[ids[i]] = _PARTICLE
        index[ids[i]] = r
    return True, changed


@njit(cache=True, nogil=True)
def table_remove(rows, entries, count):
    """Take the entries of store ``rows`` (unique; rows without one are ignored) out of a table
    of ``count`` entries: the entries past the new end that stay move, in order, into the holes
    below it. ``entries``: the table's (slot_of_row, entry_rows, entry_entity), all moved here;
    returns (holes, movers, new count) so the caller moves each field
    ``field[holes] = field[movers]``."""
    slot_of_row, entry_rows, entry_entity = entries
    slots = np.empty(rows.shape[0], dtype=np.int64)
    k = 0
    for i in range(rows.shape[0]):
        s = slot_of_row[rows[i]]
        if s >= 0:
            slots[k] = s
            k += 1
    slots = np.sort(slots[:k])
    end = count - k
    leaving = np.zeros(count - end, dtype=np.bool_)
    n_holes = 0
    for i in range(k):
        if slots[i] < end:
            n_holes += 1
        else:
            leaving[slots[i] - end] = True
    holes = slots[:n_holes].copy()  # sorted: the holes below the new end come first
    movers = np.empty(n_holes, dtype=np.int64)
    m = 0
    for j in range(count - end):
        if not leaving[j]:
            movers[m] = end + j
            m += 1
    for i in range(k):
        slot_of_row[entry_rows[slots[i]]] = -1
    for i in range(n_holes):
        entry_rows[holes[i]] = entry_rows[movers[i]]
        entry_entity[holes[i]] = entry_entity[movers[i]]
        slot_of_row[entry_rows[holes[i]]] = holes[i]
    return holes, movers, end


@njit(cache=True, nogil=True)
def table_slots(rows, entities, entries, count):
    """Slots for entries of store ``rows`` (unique) of a table of ``count`` entries: a row's
    own if it has one, else the next new one, in order. Of ``entries`` (as
    :func:`table_remove`'s), writes ``entry_rows`` and ``slot_of_row`` of the new ones and
    ``entry_entity`` of all (the caller grew them to ``count + len(rows)``). Returns (slots, how
    many are new)."""
    slot_of_row, entry_rows, entry_entity = entries
    slots = np.empty(rows.shape[0], dtype=np.int64)
    end = count
    for i in range(rows.shape[0]):
        s = slot_of_row[rows[i]]
        if s < 0:
            s = end
            end += 1
            entry_rows[s] = rows[i]
            slot_of_row[rows[i]] = s
        slots[i] = s
        entry_entity[s] = entities[i]
    return slots, end - count


@njit(cache=True, nogil=True)
def table_churn(removed, rows, entities, entries, count):
    """A batch's despawns and spawns on one table, keeping its order: the entries of store
    rows ``removed`` go, and store ``rows`` (unique, with ``entities``) get entries; a new
    entry takes the slot its row's old entry had if that row was just freed (a churning
    world refills its holes, so its table keeps the order it had, and a model walking it
    keeps walking the rows in order), then the other holes in order, then new slots at the
    end; holes left over are filled from the end, in order, as :func:`table_remove` does.

    Moves ``entries`` (as :func:`table_remove`'s, grown by the caller to
    ``count + len(rows)``). Returns (holes, movers, slots, new count, how many entries are
    new): the caller moves each field ``field[holes] = field[movers]`` first, then writes the
    new values ``field[slots] = values``. Each entry adds its own row's term only, so which
    slot it holds changes no bit of any model's result.
    """
    slot_of_row, entry_rows, entry_entity = entries
    k, n = removed.shape[0], rows.shape[0]
    freed = np.empty(k, dtype=np.int64)  # the slots the removed rows' entries held
    h = 0
    for i in range(k):
        r = removed[i]
        s = slot_of_row[r]
        if s >= 0:
            slot_of_row[r] = -2 - s  # freed here, had slot s: for a new entry of the same row
            entry_rows[s] = -1  # a hole
            freed[h] = s
            h += 1
    slots = np.empty(n, dtype=np.int64)
    fresh = 0
    for i in range(n):
        r = rows[i]
        code = slot_of_row[r]
        if code <= -2:  # its row's old slot
            s = -2 - code
            entry_rows[s] = r
            slot_of_row[r] = s
            fresh += 1
        elif code >= 0:  # the row has an entry already: its values are replaced
            s = code
        else:
            s = -1  # a slot below
        slots[i] = s
        if s >= 0:
            entry_entity[s] = entities[i]
    for i in range(k):
        r = removed[i]
        if slot_of_row[r] <= -2:
            slot_of_row[r] = -1  # freed and not refilled
    holes = np.sort(freed[:h])
    left = 0
    for i in range(h):
        if entry_rows[holes[i]] == -1:
            holes[left] = holes[i]
            left += 1
    holes = holes[:left]  # the holes no row took back, ascending
    j = 0
    end = count
    for i in range(n):
        if slots[i] < 0:
            if j < left:
                s = holes[j]
                j += 1
            else:
                s = end
                end += 1
            slots[i] = s
            entry_rows[s] = rows[i]
            entry_entity[s] = entities[i]
            slot_of_row[rows[i]] = s
            fresh += 1
    holes = holes[j:]  # still holes: fill them from the end, in order
    new_end = end - holes.shape[0]
    below = 0
    while below < holes.shape[0] and holes[below] < new_end:
        below += 1
    movers = np.empty(below, dtype=np.int64)
    m = 0
    for s in range(new_end, end):
        if m < below and entry_rows[s] != -1:
            movers[m] = s
            m += 1
    for i in range(below):
        target, source = holes[i], movers[i]
        entry_rows[target] = entry_rows[source]
        entry_entity[target] = entry_entity[source]
        slot_of_row[entry_rows[target]] = target
    for i in range(n):  # an entry that moved down is a new one's too
        slots[i] = slot_of_row[rows[i]]
    return holes[:below].copy(), movers, slots, new_end, fresh


@njit(cache=True, nogil=True)
def table_churn_floats(removed, rows, entities, entries, count, fields, values):
    """:func:`table_churn` for a table whose fields are all float64 scalars, moving and writing
    them too: ``fields`` the table's arrays, ``values`` the new entries' (n,), in one order
    (tuples of 1-D float64 arrays). Returns (new count, how many entries are new)."""
    holes, movers, slots, end, fresh = table_churn(removed, rows, entities, entries, count)
    for j in range(len(fields)):
        field, value = fields[j], values[j]
        for i in range(holes.shape[0]):
            field[holes[i]] = field[movers[i]]
        for i in range(slots.shape[0]):
            field[slots[i]] = value[i]
    return end, fresh


@njit(cache=True, nogil=True)
def linked_slots(rows, head, nxt, alive):
    """The live springs with an end in one of ``rows``: their slots, ascending and unique
    (int64). ``head`` (per row) and ``nxt`` (per node) chain each row's spring nodes, node =
    2 slot + end; ``alive`` (per slot) marks the live ones."""
    count = 0
    for i in range(rows.shape[0]):
        node = head[rows[i]]
        while node >= 0:
            count += 1
            node = nxt[node]
    found = np.empty(count, dtype=np.int64)
    count = 0
    for i in range(rows.shape[0]):
        node = head[rows[i]]
        while node >= 0:
            if alive[node >> 1]:
                found[count] = node >> 1
                count += 1
            node = nxt[node]
    return np.unique(found[:count])
