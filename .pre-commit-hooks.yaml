# pre-commit hooks for repositories that hold Kintsugi KBs (`kintsugi fmt`, see docs/TESTING.md)
- id: kintsugi-fmt
  name: kintsugi fmt --write
  description: rewrite .kb files in the canonical format (the commit fails when a file changed)
  entry: kintsugi fmt --write
  language: python
  files: \.kb$
- id: kintsugi-fmt-check
  name: kintsugi fmt --check
  description: fail when a .kb file is not in the canonical format
  entry: kintsugi fmt --check
  language: python
  files: \.kb$
