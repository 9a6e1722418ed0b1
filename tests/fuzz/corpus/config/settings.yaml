%YAML:1.0
filter.sigma_acc_mps2: 1.5
filter.max_iterations: 7
filter.whole_real: 3.0
run.verbose: true
run.quiet: false
run.one: 1
run.name: "tumble"
run.bare_word: maybe
run.not_finite: .nan
run.list: [ 1, 2, 3 ]
run.nested: { a: 1 }
