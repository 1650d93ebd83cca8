"""The compiled bookkeeping of a churning frame against the step-by-step calls it replaces.

A batch of despawns then spawns applied in one call (``ParticleStore.replace``,
``RowTable.churn``) must leave the store exactly as ``remove`` then ``add`` do, and each table with the same entries
(row, entity, values) as ``remove`` then ``put``, its slots consistent, and a refilled row in the
slot its old entry had (so a churning table keeps its order).
"""

from __future__ import annotations

import numpy as np
import pytest

from motes.components import Anchor, Drag
from motes.ecs.changes import Changes, ParticleSpawn
from motes.ecs.entities import BatchEffects, Entities
from motes.ecs.particle_store import PARTICLE, PENDING_PARTICLE, ParticleStore
from motes.ecs.tables import RowTable

STORE_COLUMNS = ("position", "velocity", "force", "mass", "inverse_mass", "inverse_mass_xyz",
                 "born", "row_entity")  # fmt: skip


def filled_store(rng: np.random.Generator, n: int) -> tuple[ParticleStore, np.ndarray]:
    store = ParticleStore()
    ids = store.ids.allocate(n, PENDING_PARTICLE)
    masses = rng.uniform(0.5, 2.0, n)
    masses[rng.random(n) < 0.1] = np.inf
    store.add(ids, rng.normal(0, 1, (n, 3)), rng.normal(0, 1, (n, 3)), masses, 0.25)
    return store, ids


def entries(table: RowTable) -> dict[int, tuple]:
    """Row -> (entity, values) of every entry, and a check that the slots agree."""
    out = {}
    for slot in range(table.count):
        row = int(table.rows[slot])
        assert table.slot_of_row[row] == slot
        values = tuple(np.asarray(table.field(name)[slot]).tolist() for name in table._fields)
        out[row] = (int(table.entities[slot]), values)
    assert np.count_nonzero(table.slot_of_row >= 0) == table.count
    return out


@pytest.mark.parametrize("seed", range(12))
def test_a_store_replace_is_remove_then_add(seed):
    rng = np.random.default_rng(seed)
    one, _ = filled_store(np.random.default_rng(seed), 50)
    two, _ = filled_store(np.random.default_rng(seed), 50)
    for frame in range(6):
        live = one.row_entity[: one.rows][one.row_entity[: one.rows] >= 0]
        gone = np.sort(rng.choice(live, min(live.size, int(rng.integers(0, 20))), replace=False))
        n = int(rng.integers(0, 25))
        new = one.ids.allocate(n, PENDING_PARTICLE)
        two.ids.allocate(n, PENDING_PARTICLE)
        position, velocity = rng.normal(0, 1, (n, 3)), rng.normal(0, 1, (n, 3))
        mass = rng.uniform(0.5, 2.0, n)
        one.ids.marked[gone] = 1  # as despawn_many leaves them
        shuffled = rng.permutation(gone)  # in any order
        changed = one.replace(shuffled, new, position, velocity, mass, 0.5 * frame)
        assert changed is not None
        assert np.array_equal(changed[: gone.size], two.ids.index[shuffled])
        two.remove(gone)
        assert np.array_equal(
            changed[gone.size :], two.add(new, position, velocity, mass, 0.5 * frame)
        )
        assert not one.ids.marked.any()
        for name in STORE_COLUMNS:
            assert np.array_equal(getattr(one, name), getattr(two, name), equal_nan=True), name
        for name in ("rows", "live", "capacity", "ordered", "_free_count", "mass_version"):
            assert getattr(one, name) == getattr(two, name), name
        assert np.array_equal(one.ids.kind, two.ids.kind)
        assert np.array_equal(one.ids.index, two.ids.index)


def test_a_churning_queue_that_despawns_an_id_that_is_no_particle_changes_nothing():
    """Entities.churn, the one fast path, leaves such a queue (an id passed over by skip_ids,
    never made) to the general way, having changed nothing."""
    entities = Entities()
    ids = entities.store.ids.allocate(10, PENDING_PARTICLE)
    entities.spawn(ParticleSpawn(ids, np.ones((10, 3)), np.ones((10, 3)), np.ones(10)), 0.0,
                   BatchEffects())  # fmt: skip
    skipped = entities.store.ids.next_id
    entities.store.ids.skip_to(skipped + 1)
    new = entities.store.ids.allocate(2, PENDING_PARTICLE)
    changes = Changes(despawn_arrays=[np.array([ids[0], skipped])])
    changes.spawns.append(ParticleSpawn(new, np.zeros((2, 3)), np.zeros((2, 3)), np.ones(2)))
    store = entities.store
    kept = {name: getattr(store, name).copy() for name in STORE_COLUMNS}
    touched = BatchEffects()
    assert not entities.churn(changes, 0.0, touched)
    for name in STORE_COLUMNS:
        assert np.array_equal(getattr(store, name), kept[name]), name
    assert store.ids.kind[ids[0]] == PARTICLE and store.live == 10 and touched == BatchEffects()


@pytest.mark.parametrize("kind", [Drag, Anchor])  # all-float fields in the kernel, and not
@pytest.mark.parametrize("seed", range(12))
def test_a_table_churn_holds_what_remove_then_put_hold_and_keeps_refilled_slots(kind, seed):
    rng = np.random.default_rng(seed)
    one, two = RowTable(kind, 400), RowTable(kind, 400)

    def values(n):
        if kind is Drag:
            return {"k1": rng.uniform(0, 1, n), "k2": rng.uniform(0, 1, n)}
        return {"point": rng.normal(0, 1, (n, 3)), "stiffness": rng.uniform(1, 2, n),
                "rest_length": rng.uniform(0, 1, n), "bungee": rng.random(n) < 0.5}  # fmt: skip

    rows = rng.permutation(300)[:80]
    start = values(80)
    one.put(rows, rows + 1000, start)
    two.put(rows, rows + 1000, start)
    free = [int(r) for r in rng.permutation(np.setdiff1d(np.arange(300), rows))]
    for _ in range(8):
        held = one.rows.copy()
        removed = np.sort(rng.choice(held, int(rng.integers(0, 30)), replace=False))
        # New rows: some just freed (refilled), some never used, in any order.
        back = rng.choice(removed, int(rng.integers(0, removed.size + 1)), replace=False)
        other = [free.pop() for _ in range(int(rng.integers(0, 20)))]
        new = rng.permutation(np.concatenate([back, other]).astype(np.int64))
        add = values(new.size)
        old_slots = {int(r): int(one.slot_of_row[r]) for r in back}
        mid = one.churn(removed, new, new + 5000, add)
        two.remove(removed)
        assert mid == two.count
        two.put(new, new + 5000, add)
        assert entries(one) == entries(two)
        for row, slot in old_slots.items():
            assert one.slot_of_row[row] == slot or slot >= one.count  # its old slot, kept
        free += [int(r) for r in np.setdiff1d(removed, back)]
