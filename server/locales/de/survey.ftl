# Der Fragebogen (/survey) und warum eine Antwort abgelehnt wird (die Seite
# und die JSON-API). Jede Meldung hier gibt es in jeder Sprache.

survey-heading = Zu Ihrer Erfahrung
survey-lead-source = Sophies Protokoll ist vollständig. Bitte bewerten Sie jede Aussage von 1 (stimme überhaupt nicht zu) bis 7 (stimme voll zu). Jede Aussage braucht eine Antwort.
survey-lead = { $pages ->
    [one] Sophies Protokoll ist vollständig. Bitte beantworten Sie jede Frage; nur die als „optional“ markierten dürfen leer bleiben.
   *[other] Sophies Protokoll ist vollständig. Bitte beantworten Sie jede Frage auf den { $pages } Seiten unten und senden Sie am Ende alle zusammen ab; nur die als „optional“ markierten dürfen leer bleiben.
}
survey-page = Seite { $page } von { $pages }
survey-page-titled = Seite { $page } von { $pages }: { $title }
survey-optional = (optional)
survey-range = ({ $min } bis { $max })
survey-send = Meine Antworten senden
survey-hint-scale = Bitte wählen Sie eine Antwort zu dieser Aussage.
survey-hint-multiple = Bitte wählen Sie mindestens eine Antwort.
survey-hint-choice = Bitte wählen Sie eine Antwort.
survey-hint-number = Bitte geben Sie eine Zahl von { $min } bis { $max } an.
survey-hint-whole-number = Bitte geben Sie eine ganze Zahl von { $min } bis { $max } an.
survey-hint-text = Bitte prüfen Sie diese Antwort: höchstens { $max } Zeichen.
survey-hint-required-text = Bitte prüfen Sie diese Antwort: höchstens { $max } Zeichen, und nicht leer.
survey-comment-too-long = der Kommentar ist länger als { $max } Zeichen
survey-please-answer = bitte beantworten Sie { $items }
survey-no-such-item = der Fragebogen hat keine Frage { $items }
survey-not-the-source = diese Studie hat einen eigenen Fragebogen: senden Sie die Antworten nach Frage-ID, als `items`
survey-malformed = Frage `{ $item }`: geben Sie eine Zahl, einen Text oder eine Liste von Optionen an
survey-why-missing = bitte beantworten Sie sie
survey-why-one-only = geben Sie nur eine Antwort
survey-why-scale = wählen Sie eine ganze Zahl von 1 bis { $points }
survey-why-choice = wählen Sie eine der Optionen
survey-why-not-an-option = „{ $value }“ ist keine der Optionen
survey-why-too-long = höchstens { $max } Zeichen
survey-why-number = geben Sie eine Zahl von { $min } bis { $max } an
survey-why-whole-number = geben Sie eine ganze Zahl von { $min } bis { $max } an

## Die 18 Aussagen der Originalstudie, für eine Studiendatei ohne eigenen Fragebogen
## (`survey-statement-<Thema>`; gespeichert und ausgewertet wird der englische Wortlaut).

survey-statement-enjoyment = Es hat mir Spaß gemacht, Sophie zu unterrichten.
survey-statement-play_again = Ich würde Sophie gern noch einmal unterrichten.
survey-statement-interface_clarity = Der Bildschirm und seine Bedienelemente waren leicht zu verstehen.
survey-statement-interface_responsiveness = Das Spiel reagierte prompt auf das, was ich tat.
survey-statement-character_responsiveness = Sophie reagierte auf meine Rückmeldungen.
survey-statement-understood_intentions = Ich konnte erkennen, was Sophie als Nächstes tun wollte.
survey-statement-improvement = Sophie wurde mit der Zeit besser in der Aufgabe.
survey-statement-useless_actions = Sophie verbrachte viel Zeit mit sinnlosen Handlungen.
survey-statement-understood_doing = Ich verstand, was Sophie tat.
survey-statement-understood_goals = Ich verstand, was Sophie erreichen wollte.
survey-statement-understood_errors = Ich verstand, warum Sophie ihre Fehler machte.
survey-statement-told_undecided = Ich konnte erkennen, wann Sophie unsicher war, was sie als Nächstes tun sollte.
survey-statement-teacher_effect = Mein Unterricht hat spürbar verbessert, wie Sophie lernte.
survey-statement-understood_direction = Ich konnte erkennen, worauf Sophies Aufmerksamkeit gerichtet war.
survey-statement-investment_paid_off = Die Mühe, die ich in Sophies Unterricht gesteckt habe, hat sich gelohnt.
survey-statement-reward_aboutness = Wenn ich eine Rückmeldung gab, wusste ich, auf welche von Sophies Handlungen sie sich bezog.
survey-statement-needed_less = Mit der Zeit brauchte Sophie weniger Hilfe von mir.
survey-statement-ml_experience = Ich habe Erfahrung mit maschinellem Lernen.
survey-scale-disagree = stimme überhaupt nicht zu
survey-scale-agree = stimme voll und ganz zu
survey-comment = Möchten Sie uns noch etwas mitteilen? (optional)
