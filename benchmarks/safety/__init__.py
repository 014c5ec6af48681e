"""Safety benchmark families (see benchmarks/bench_safety.py)."""
