# expect: - | must be a mapping of keys
- layout
- free
