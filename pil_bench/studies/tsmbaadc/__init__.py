"""The paper's study: Labbadi et al.'s TSMBAADC against FCS1-FCS3 (Tables 2-5), flown on the
bench. ``plan`` says what ``pil-compare`` flies, ``judge`` turns the run folders into the data
of tables.json, ``render`` writes report.md from that data alone, ``theory`` computes FCS4's
settling bounds from the gains the autopilot reports, ``paper.toml`` holds what the paper
prints and claims, ``tune`` is the search behind the tuned parameter sets, ``cli`` the two
commands. docs/architecture.md places it in the house."""
