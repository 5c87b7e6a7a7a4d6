# The paper's GPT-4o-mini setting: translation at 0; planning and validation from 0, +0.1 per refinement, up to 0.4.
name: gpt4o_mini
translation: {start: 0.0, step: 0.0, cap: 0.0}
planning: {start: 0.0, step: 0.1, cap: 0.4}
validation: {start: 0.0, step: 0.1, cap: 0.4}
