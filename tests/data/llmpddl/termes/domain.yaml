name: termes
