# expect: optimizer.penalty | expected true or false
optimizer: {penalty: sometimes}
