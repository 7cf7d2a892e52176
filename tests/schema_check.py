"""Validates YAML files against a JSON Schema, as an editor would: prints one
line per file, `ok FILE` or `bad FILE: reason`.

usage: python3 tests/schema_check.py SCHEMA.json FILE.yaml...
"""
import json
import sys

import jsonschema
import yaml

schema = json.load(open(sys.argv[1]))
validator = jsonschema.Draft202012Validator(schema)
for path in sys.argv[2:]:
    try:
        doc = yaml.safe_load(open(path))
    except yaml.YAMLError as e:
        print(f"bad {path}: yaml: {e}".replace("\n", " "))
        continue
    errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.path))
    if errors:
        e = errors[0]
        where = ".".join(str(p) for p in e.path)
        print(f"bad {path}: {where}: {e.message}".replace("\n", " "))
    else:
        print(f"ok {path}")
