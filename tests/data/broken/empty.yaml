# expect: - | expected a mapping of keys
