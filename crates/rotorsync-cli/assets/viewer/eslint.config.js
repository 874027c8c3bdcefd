// ESLint (flat config) for the replay page's own code: the recommended
// rules, an ES module running in a browser.
import js from '@eslint/js';

export default [
  js.configs.recommended,
  {
    files: ['viewer.js'],
    languageOptions: {
      ecmaVersion: 2022,
      sourceType: 'module',
      globals: {
        window: 'readonly',
        document: 'readonly',
        location: 'readonly',
        console: 'readonly',
        performance: 'readonly',
        requestAnimationFrame: 'readonly',
        atob: 'readonly',
        URLSearchParams: 'readonly',
        HTMLInputElement: 'readonly',
      },
    },
    rules: {
      'no-unused-vars': 'error',
      'prefer-const': 'error',
      eqeqeq: 'error',
    },
  },
];
