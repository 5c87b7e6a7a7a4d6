# The paper's Gemini-1.5-Flash setting: translation at 1; planning from 1.0, +0.1 per refinement, up to 1.4; validation at 2.
name: gemini
translation: {start: 1.0, step: 0.0, cap: 1.0}
planning: {start: 1.0, step: 0.1, cap: 1.4}
validation: {start: 2.0, step: 0.0, cap: 2.0}
