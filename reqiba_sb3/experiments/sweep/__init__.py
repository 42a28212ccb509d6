"""Parameter sweeps (``reqiba sweep``): definitions, settings, points and their store, backends, aggregation,
plots and the tables read from finished points."""
