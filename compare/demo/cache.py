"""A thread-safe least-recently-used cache, bounded by entry count and by bytes. The HTTP threads read it
(``/img/...`` and repeated ``/api/render`` calls) while the render worker fills it, so every access holds one lock.
"""
from __future__ import annotations

import threading
from collections import OrderedDict


class LRUCache:
    """Keep the most recently used entries, at most ``max_entries`` and ``max_bytes`` of them.

    Parameters
    ----------
    max_entries : int
        Entries kept at most; the least recently used goes first.
    max_bytes : int, optional
        Total size kept at most, as told by ``put(..., size=...)``. An entry
        larger than this alone is not kept at all.
    on_evict : callable, optional
        ``on_evict(key, value)`` for each value evicted, replaced or not kept
        (called after the lock is released): what frees what a value holds.
    """

    def __init__(self, max_entries: int, max_bytes: int | None = None, on_evict=None):
        if max_entries < 1:
            raise ValueError(f"max_entries must be at least 1, got {max_entries}")
        self.max_entries = max_entries
        self.max_bytes = max_bytes
        self.on_evict = on_evict
        self._entries: OrderedDict = OrderedDict()  # key -> (value, size)
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key, default=None):
        """The value under ``key`` (now the most recently used), or ``default``."""
        with self._lock:
            if key not in self._entries:
                return default
            self._entries.move_to_end(key)
            return self._entries[key][0]

    def put(self, key, value, size: int = 0) -> None:
        """Store ``value`` under ``key``, evicting the least recently used entries beyond the bounds."""
        gone = []
        with self._lock:
            if key in self._entries:
                old, old_size = self._entries.pop(key)
                self._bytes -= old_size
                if old is not value:
                    gone.append((key, old))
            if self.max_bytes is not None and size > self.max_bytes:
                gone.append((key, value))
            else:
                self._entries[key] = (value, size)
                self._bytes += size
            while len(self._entries) > self.max_entries or (
                    self.max_bytes is not None and self._bytes > self.max_bytes):
                evicted_key, (evicted, evicted_size) = self._entries.popitem(last=False)
                self._bytes -= evicted_size
                gone.append((evicted_key, evicted))
        if self.on_evict is not None:
            for pair in gone:
                self.on_evict(*pair)

    def discard(self, key) -> None:
        """Remove ``key``'s entry, if any (``on_evict`` is told)."""
        with self._lock:
            found = self._entries.pop(key, None)
            if found is not None:
                self._bytes -= found[1]
        if found is not None and self.on_evict is not None:
            self.on_evict(key, found[0])

    def clear(self) -> None:
        """Remove every entry (``on_evict`` is told of each, least recently used first)."""
        with self._lock:
            gone = [(key, value) for key, (value, _) in self._entries.items()]
            self._entries.clear()
            self._bytes = 0
        if self.on_evict is not None:
            for pair in gone:
                self.on_evict(*pair)

    def __contains__(self, key) -> bool:
        with self._lock:
            return key in self._entries

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)

    def stats(self) -> dict:
        """``{"entries", "bytes", "max_entries", "max_bytes"}`` for ``/api/health``."""
        with self._lock:
            return {"entries": len(self._entries), "bytes": self._bytes,
                    "max_entries": self.max_entries, "max_bytes": self.max_bytes}
