"""Identity of OCC sub-shapes (edges, vertices) across listings.

Two listings of one shape's sub-shapes hold different Python objects for
the same sub-shape, possibly in different orientations; ``isSame`` (same
TShape and location, any orientation) is the identity, and ``hashCode``,
which ignores the orientation too, buckets the comparisons."""


class ShapeRegistry:
    """Identity set of sub-shapes: hashCode buckets, isSame inside a
    bucket.  ``items[k]`` is the first shape added as item k."""

    def __init__(self):
        self._by_hash = {}
        self.items = []

    def find(self, shape):
        """Index of the item that isSame `shape`, or None."""
        for k in self._by_hash.get(shape.hashCode(), ()):
            if self.items[k].isSame(shape):
                return k
        return None

    def add(self, shape):
        """Index of `shape`'s item, added when new."""
        k = self.find(shape)
        if k is None:
            k = len(self.items)
            self.items.append(shape)
            self._by_hash.setdefault(shape.hashCode(), []).append(k)
        return k
