"""``lookout results``: a results page whose tables are made from the records they name, never
typed. Layout: ``page`` (markers, regenerating, diffs), ``records`` (report.json, paired and
eval files), ``blocks`` (the kinds of block), ``command`` (the CLI)."""
