"""Test helper: keep every figure a module's figure factory makes, to look at what was drawn."""


def kept_figures(monkeypatch, module, factory: str) -> list:
    """Patch ``module.factory`` (e.g. plotting's ``_figure``) so that each Figure it returns is also
    appended to the returned list."""
    made = []
    real = getattr(module, factory)

    def keep(*a, **k):
        made.append(real(*a, **k))
        return made[-1]

    monkeypatch.setattr(module, factory, keep)
    return made
