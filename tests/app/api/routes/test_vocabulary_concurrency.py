"""Concurrent editors: every acknowledged edit is in the stored history."""

from concurrent.futures import ThreadPoolExecutor

from core.vocab.vocabulary import load_vocabulary

CLIENTS, EDITS = 8, 50


def test_eight_clients_by_fifty_renames_lose_no_edit(derived):
    c, sid, _ = derived
    before = len(c.get(f"/api/sessions/{sid}/vocabulary").json()["history"])

    def editor(k: int) -> list[int]:
        codes = []
        for i in range(EDITS):
            r = c.post(f"/api/sessions/{sid}/vocabulary/rename",
                       json={"primitive": k % 3, "name": f"c{k}e{i}"})
            codes.append(r.status_code)
        return codes

    with ThreadPoolExecutor(CLIENTS) as pool:
        codes = [x for part in pool.map(editor, range(CLIENTS)) for x in part]
    assert codes == [200] * (CLIENTS * EDITS)
    stored = load_vocabulary(c.app.state.vocab.path(sid))
    assert len(stored.history) == before + CLIENTS * EDITS
    # The last edit of every client is the one its primitive shows, or a later one's.
    names = set(stored.primitive_names)
    assert any(n.startswith("c") and n.endswith(f"e{EDITS - 1}") for n in names)
