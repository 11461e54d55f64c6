name: café
duration: 2
