"""The architecture search (`sngnn search`, `sngnn table`) on Optuna studies.

- `study`: the search itself (studies per architecture and transform, the paired queue, workers);
- `defaults`: names and defaults that need no Optuna (the CLI reads them without importing it);
- `pruners`: the pruners offered, and the replay that chose the default;
- `table`: the markdown tables read from a study, and the import of old JSON-lines results.

Only `defaults` may be imported without the ``search`` extra (Optuna); the node never imports
any of this.
"""
