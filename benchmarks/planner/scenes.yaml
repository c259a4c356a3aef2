# Benchmark scenes: objects only (id, type, colour, fruit shape). Types from
# skills.registry.ALL_TYPES; colours are the named colours of docs/contracts.md §1.
kitchen:
  - {id: red_cup, type: cup, color: red}
  - {id: blue_cup, type: cup, color: blue}
  - {id: bowl, type: bowl, color: yellow}
  - {id: plate, type: plate, color: white}
  - {id: bottle, type: bottle, color: green}
cutting:
  - {id: knife, type: knife, color: gray}
  - {id: apple, type: fruit, color: red, shape: apple}
  - {id: banana, type: fruit, color: yellow, shape: banana}
  - {id: orange, type: fruit, color: orange, shape: orange}
  - {id: bowl, type: bowl, color: white}
  - {id: plate, type: plate, color: blue}
appliances:
  - {id: oven, type: oven, color: gray}
  - {id: cabinet, type: cabinet, color: brown}
  - {id: drawer, type: drawer, color: white}
  - {id: button, type: button, color: red}
  - {id: block, type: block, color: green}
  - {id: cup, type: cup, color: blue}
hanging:
  - {id: white_mug, type: mug, color: white}
  - {id: red_mug, type: mug, color: red}
  - {id: hook, type: hook, color: gray}
  - {id: basket, type: basket, color: brown}
  - {id: cup, type: cup, color: blue}
blocks:
  - {id: red_block, type: block, color: red}
  - {id: blue_block, type: block, color: blue}
  - {id: green_block, type: block, color: green}
  - {id: plate, type: plate, color: white}
  - {id: basket, type: basket, color: brown}
  - {id: button, type: button, color: yellow}
  - {id: drawer, type: drawer, color: gray}
