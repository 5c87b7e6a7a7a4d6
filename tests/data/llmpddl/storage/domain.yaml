name: storage-propositional
