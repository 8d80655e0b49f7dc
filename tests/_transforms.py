"""A user transform for the tests: a Transform with only its four abstract methods.

It delegates to an :class:`~ctrlbounds.EpsTransform` and inherits every
generic default of :class:`~ctrlbounds.Transform` (``margin`` from the
rounded output, the bisecting ``eps_at_margin``, ``compile``,
``compile_scalar``, ...), so that a test can hold a default against the
compiled or closed-form method it stands in for.
"""

from ctrlbounds.transforms.base import Transform


class Delegating(Transform):
    """A user transform over an EpsTransform with only the four abstract methods."""

    def __init__(self, inner):
        self.inner, self.corridor = inner, inner.corridor

    def phi(self, eps, t):
        return self.inner.phi(eps, t)

    def inverse(self, y, t):
        return self.inner.inverse(y, t)

    def deps(self, eps, t):
        return self.inner.deps(eps, t)

    def dt(self, eps, t):
        return self.inner.dt(eps, t)
