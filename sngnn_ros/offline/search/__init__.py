"""The architecture search (`sngnn search`, `sngnn table`) on Optuna studies.

- `study`: the search itself (studies per architecture and transform, the paired queue, workers);
- `defaults`: names and defaults that need no Optuna (the CLI reads them without importing it);
- `pruners`: the pruners offered, and the replay that chose the default;
- `table`: the markdown tables read from a study, and the import of old JSON-lines results;
- `compare`: the paper's Table 1 at the full training budget (`sngnn compare`): fixed sizes,
  the teacher's recipe, several seeds per architecture, cost per pose;
- `markdown`: the generated blocks of the docs.

Only `defaults`, `compare` and `markdown` may be imported without the ``search`` extra
(Optuna); the node never imports any of this.
"""
