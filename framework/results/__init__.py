"""The results layer: a run's Dataset (``rheosim.results.io``), sweep stores, the ``ds.rheo``
accessor, checked inputs, atomic outputs and export."""
